// How long OpenMP's idle threads spin (LibTorch's CPU kernels run on libgomp here).
//
// Between parallel regions libgomp's threads spin for about 300,000 iterations before they sleep.
// Alone on the cores that is cheapest; where another busy process shares them (a build, another
// job: with the kernel's per-session scheduling groups even at nice 19) the spinning thread uses
// up the time its partner needed, and every region waits a scheduler slice. Measured on 2 cores,
// 2 threads, beside one busy loop started in another session
// (`setsid nice -n 19 sh -c 'while :; do :; done'`), BM_TrainStep/lite_mono1:
//   libgomp's default          alone 617 ms, beside it 24,459 ms (40x);
//   GOMP_SPINCOUNT=3000        alone 633 ms, beside it  1,678 ms;
//   OMP_WAIT_POLICY=PASSIVE    alone 727 ms, beside it  1,231 ms.
// libgomp reads these variables only while it loads, before main(), so setting them needs a
// fresh start of the program.
#pragma once

#include <string>

namespace movedepth {

// Where neither OMP_WAIT_POLICY nor GOMP_SPINCOUNT is set: sets GOMP_SPINCOUNT=3000 and starts
// the program again with the same arguments (execv of /proc/self/exe; about 0.6 s of loading the
// libraries again). Only where /proc/self/exe has argv[0]'s file name (not when started through
// the dynamic loader, valgrind or an emulator). Returns only when there was nothing to do or the
// restart failed (then libgomp's default stays). The report is the environment's value, not
// what libgomp made of it. Call first thing in main(), for the long-running commands.
void RestartWithOpenMpSpinCount(char** argv);

// What is in effect: "GOMP_SPINCOUNT=<n>", "OMP_WAIT_POLICY=<p>" or "libgomp default".
std::string OpenMpWaitSetting();

}  // namespace movedepth
