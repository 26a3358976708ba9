// The user's console kept apart from what libraries write to stderr.
//
// libpng ("libpng error: IDAT: CRC error"), FFmpeg ("[h264 @ 0x..] error while decoding"), Mesa and
// PCL print straight to file descriptor 2. Once CaptureLibraryOutput() has run, descriptor 2 is a
// private temporary file (or, during a reconstruct run, that run's log) and the project's own
// messages, progress and errors go to Console(), the original stderr: ours come first and alone,
// the libraries' follow behind a header (FlushLibraryOutput) or sit in run.log.
//
// Process-wide state, not thread-safe to reconfigure: call CaptureLibraryOutput, SendLibraryOutputTo,
// StopSendingLibraryOutput and FlushLibraryOutput from the main thread. Writing through Console()
// is safe from any thread. Sanitizer reports and std::terminate messages go to the console.
#pragma once

#include <cstdio>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

// Moves descriptor 2 to a private (unlinked) temporary file. Idempotent; on failure (no temporary
// folder) nothing changes and the error says why.
Status CaptureLibraryOutput();

// Our messages: the original stderr (unbuffered), or plain stderr when nothing was captured.
FILE* Console();

// From now on library output is appended to `path` (a run log), after what was captured so far.
// The file is created when missing. Errors name the file.
Status SendLibraryOutputTo(const std::string& path);

// Library output goes back to the private file (call before the log named above is renamed or
// closed for good).
void StopSendingLibraryOutput();

// Writes what the libraries printed since the last flush to the console, each line indented under
// "movedepth: messages from libraries:", and empties the private file. Nothing when there is none.
void FlushLibraryOutput();

}  // namespace movedepth
