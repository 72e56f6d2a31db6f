// engine/util/file_io: atomic writes, JSON files and their errors, directories.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "engine/input_error.hpp"
#include "engine/util/file_io.hpp"

using namespace ss;

namespace {

struct TempDir {
  std::string path;
  TempDir() {
    char tmpl[] = "/tmp/ss-util-XXXXXX";
    path = ::mkdtemp(tmpl);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
};

}  // namespace

TEST(FileIo, AtomicWriteReplacesTheWholeFileAndLeavesNoTemporary) {
  TempDir dir;
  const std::string path = dir.path + "/result.json";
  write_file_atomic(path, "first, and longer than the second\n");
  write_file_atomic(path, "second\n");
  EXPECT_EQ(read_text_file(path, "f"), "second\n");
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path)) files += e.exists();
  EXPECT_EQ(files, 1);
}

TEST(FileIo, AtomicWriteIntoAMissingFolderNamesTheFile) {
  TempDir dir;
  try {
    write_file_atomic(dir.path + "/no/such/f.json", "x");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/f.json"), std::string::npos) << e.what();
  }
}

TEST(FileIo, ReadingAMissingFileIsAnInputErrorOfTheField) {
  try {
    read_text_file("/nonexistent/scene.json", "scene");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "scene");
    EXPECT_NE(std::string(e.what()).find("cannot open \"/nonexistent/scene.json\""),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(read_file_if_readable("/nonexistent/scene.json"));
}

TEST(FileIo, JsonTextErrorsNameTheSourceIncludingNumbersTooLarge) {
  EXPECT_EQ(parse_json_text("{\"a\": 1}", "f.json")["a"], 1);
  for (const char* bad : {"{", "[1e400]", ""}) {
    try {
      parse_json_text(bad, "f.json");
      FAIL() << bad;
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), "f.json");
      EXPECT_NE(std::string(e.what()).find("not valid JSON"), std::string::npos) << e.what();
    }
  }
}

TEST(FileIo, JsonObjectFileIsNulloptUnlessItHoldsAnObject) {
  TempDir dir;
  const std::string path = dir.path + "/r.json";
  EXPECT_FALSE(read_json_object_file(path));
  for (const char* text : {"[1, 2]", "{\"status\": \"ok\"", "", "\"ok\""}) {
    std::ofstream(path) << text;
    EXPECT_FALSE(read_json_object_file(path)) << text;
  }
  std::ofstream(path) << "{\"status\": \"ok\"}";
  ASSERT_TRUE(read_json_object_file(path));
  EXPECT_EQ((*read_json_object_file(path))["status"], "ok");
}

TEST(FileIo, MakeDirectoriesIsMkdirMinusP) {
  TempDir dir;
  make_directories(dir.path + "/a/b/c");
  make_directories(dir.path + "/a/b/c");  // again: nothing to do
  EXPECT_TRUE(std::filesystem::is_directory(dir.path + "/a/b/c"));
  make_directories("");
  std::ofstream(dir.path + "/file") << "x";
  try {
    make_directories(dir.path + "/file/sub");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("cannot create directory \"" + dir.path + "/file/sub\": ", 0),
        0u)
        << e.what();
  }
}

TEST(FileIo, TextTailDropsTrailingNewlinesThenKeepsTheEnd) {
  EXPECT_EQ(text_tail("error\n\n", 100), "error");
  EXPECT_EQ(text_tail("0123456789\n", 4), "...6789");
  EXPECT_EQ(text_tail("", 4), "");
}
