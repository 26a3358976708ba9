// Atomic writes and the depth / unit PNG formats (core/file_util.h).
#include "movedepth/core/file_util.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;

TEST(FileUtil, AtomicWriteLeavesNoTemporaryAndReplaces) {
  TempDir dir;
  ASSERT_TRUE(WriteFileAtomically(dir / "a.txt", "one").ok());
  ASSERT_TRUE(WriteFileAtomically(dir / "a.txt", "two").ok());
  std::ifstream in(dir / "a.txt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text, "two");
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1) << "no temporary file is left behind";
  const Status s = WriteFileAtomically(dir / "no/such/folder/x.txt", "x");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("no/such/folder/x.txt"), std::string::npos) << s.message();
}

TEST(FileUtil, ReadFileBytesReturnsEveryByteOrNamesTheFile) {
  TempDir dir;
  std::string bytes(300000, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>((i * 7919) % 251);
  ASSERT_TRUE(WriteFileAtomically(dir / "b.bin", bytes).ok());
  Result<std::string> back = ReadFileBytes(dir / "b.bin");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(*back, bytes);
  ASSERT_TRUE(WriteFileAtomically(dir / "empty", "").ok());
  ASSERT_TRUE(ReadFileBytes(dir / "empty").ok());
  EXPECT_TRUE(ReadFileBytes(dir / "empty")->empty());
  Result<std::string> missing = ReadFileBytes(dir / "none.bin");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("none.bin"), std::string::npos) << missing.status().message();
  Result<std::string> folder = ReadFileBytes(dir.path());
  ASSERT_FALSE(folder.ok());
  EXPECT_NE(folder.status().message().find(dir.path()), std::string::npos) << folder.status().message();
}

TEST(FileUtil, DepthAndUnitPngsRoundTripAtTheirResolution) {
  TempDir dir;
  cv::Mat d(4, 5, CV_32F, cv::Scalar(12.3456f));
  d.at<float>(0, 0) = 0;       // invalid stays 0
  d.at<float>(1, 1) = 300.0f;  // beyond uint16 / 256 saturates
  ASSERT_TRUE(WriteDepthPng(dir / "d.png", d).ok());
  Result<cv::Mat> back = ReadDepthPng(dir / "d.png");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->type(), CV_32F);
  EXPECT_NEAR(back->at<float>(2, 2), 12.3456f, 0.5f / 256);
  EXPECT_EQ(back->at<float>(0, 0), 0.0f);
  EXPECT_NEAR(back->at<float>(1, 1), 65535.0f / 256, 1e-3);
  cv::Mat u(3, 3, CV_32F, cv::Scalar(0.25f));
  ASSERT_TRUE(WriteUnitPng(dir / "u.png", u).ok());
  Result<cv::Mat> ub = ReadUnitPng(dir / "u.png");
  ASSERT_TRUE(ub.ok());
  EXPECT_NEAR(ub->at<float>(1, 1), 0.25f, 1.0f / 65535);
  EXPECT_FALSE(ReadDepthPng(dir / "missing.png").ok());
  testing::WriteText(dir / "junk.png", "not a png");
  EXPECT_FALSE(ReadDepthPng(dir / "junk.png").ok());
}

TEST(FileUtil, ExtensionsAndExistence) {
  EXPECT_EQ(LowercaseExtension("a/B.PLY"), ".ply");
  EXPECT_EQ(LowercaseExtension("a/b"), "");
  TempDir dir;
  EXPECT_TRUE(IsDirectory(dir.path()));
  EXPECT_FALSE(FileExists(dir / "x"));
}

}  // namespace
}  // namespace movedepth
