// Tests of the experiment utilities: atomic files, checkpoint archives, CSV logs, TOML configs
// and the progress line.
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <stdexcept>
#include <string>

#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/event_writer.h"
#include "lesson/io/progress.h"
#include "lesson/io/record.h"
#include "lesson/io/toml_config.h"
#include "lesson/util/options.h"

namespace lesson::io {
namespace {

namespace fs = std::filesystem;

// The message of what f throws, or "" if it does not throw.
template <class E = std::exception>
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

// A fresh directory per test, removed afterwards.
class ExpTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("lesson_exp_" + std::to_string(::getpid()) + "_" +
                                        info->test_suite_name() + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// ---- atomic files -----------------------------------------------------------------------------

using AtomicFile = ExpTest;

TEST_F(AtomicFile, WritesReplacesAndLeavesNoTemporary) {
  fs::path p = dir_ / "a.txt";
  write_file_atomic(p, "first");
  write_file_atomic(p, std::string("sec\0nd", 6));
  EXPECT_EQ(read_file(p), std::string("sec\0nd", 6));
  write_file_atomic(p, std::vector<std::string_view>{"ab", "", "cd"});
  EXPECT_EQ(read_file(p), "abcd");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(AtomicFile, ErrorsNameThePath) {
  fs::path missing = dir_ / "nope.txt";
  EXPECT_NE(error_of([&] { read_file(missing); }).find(missing.string()), std::string::npos);
  fs::path in_missing_dir = dir_ / "no_dir" / "x.txt";
  EXPECT_NE(error_of([&] { write_file_atomic(in_missing_dir, "x"); }).find(in_missing_dir.string()),
            std::string::npos);
  EXPECT_NE(error_of([&] { read_file(dir_); }).find(dir_.string()), std::string::npos);
}

// A run's optional JSON files: absent, damaged or not an object read as null; an object as itself.
TEST_F(AtomicFile, ReadJsonObjectTakesOnlyAnObject) {
  EXPECT_TRUE(read_json_object(dir_ / "absent.json").is_null());
  write_file_atomic(dir_ / "cut.json", "{\"finished\": tr");  // a file cut short
  EXPECT_TRUE(read_json_object(dir_ / "cut.json").is_null());
  write_file_atomic(dir_ / "list.json", "[1, 2]");
  EXPECT_TRUE(read_json_object(dir_ / "list.json").is_null());
  write_file_atomic(dir_ / "s.json", "{\"finished\": true, \"env_steps\": 5}");
  const auto j = read_json_object(dir_ / "s.json");
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("env_steps"), 5);
  EXPECT_NE(error_of([&] { read_json_object(dir_); }).find(dir_.string()), std::string::npos);  // not a file
}

// A file outside the test's directory that a planted link points at: it must stay as it is.
struct Outside {
  explicit Outside(const fs::path& dir) : path(dir.string() + "_outside.txt") { write_file_atomic(path, "precious\n"); }
  ~Outside() { fs::remove(path); }
  bool untouched() const { return read_file(path) == "precious\n"; }
  fs::path path;
};

TEST_F(AtomicFile, TemporariesGetFreshNamesSoPlantedLinksAreNotFollowed) {
  Outside outside(dir_);
  const fs::path p = dir_ / "latest.ckpt";
  // Every name the old scheme used, and the new scheme's prefix with likely suffixes, planted.
  fs::create_symlink(outside.path, dir_ / fmt::format("latest.ckpt.tmp.{}", ::getpid()));
  for (const char* s : {"AAAAAA", "000000", "XXXXXX"})
    fs::create_symlink(outside.path, dir_ / (".latest.ckpt.tmp." + std::string(s)));
  write_file_atomic(p, "new");
  EXPECT_EQ(read_file(p), "new");
  EXPECT_TRUE(outside.untouched());
  // A link at the target itself is replaced by the rename, not written through.
  const fs::path linked = dir_ / "summary.json";
  fs::create_symlink(outside.path, linked);
  write_file_atomic(linked, "{}");
  EXPECT_FALSE(fs::is_symlink(linked));
  EXPECT_EQ(read_file(linked), "{}");
  EXPECT_TRUE(outside.untouched());
}

TEST_F(AtomicFile, TempFileIsNewAndRemovedUnlessCommitted) {
  fs::path made;
  {
    TempFile t(dir_, "plot_", ".dat");
    made = t.path();
    EXPECT_TRUE(fs::is_regular_file(made));
    EXPECT_EQ(made.parent_path(), dir_);
    EXPECT_TRUE(made.filename().string().starts_with("plot_"));
    EXPECT_TRUE(made.filename().string().ends_with(".dat"));
    t.write("x");
  }
  EXPECT_FALSE(fs::exists(made));
  TempFile a(dir_, "p_"), b(dir_, "p_");
  EXPECT_NE(a.path(), b.path());
  a.write("kept");
  a.commit(dir_ / "kept.txt");
  EXPECT_EQ(read_file(dir_ / "kept.txt"), "kept");
}

TEST_F(AtomicFile, WritersInPlaceRefuseLinksAndSpecialFiles) {
  Outside outside(dir_);
  const fs::path csv = dir_ / "progress.csv";
  fs::create_symlink(outside.path, csv);
  for (bool resume : {false, true}) {
    const std::string e = error_of([&] { CsvWriter w(csv, {"a"}, resume); });
    EXPECT_NE(e.find("symbolic link"), std::string::npos) << e;
    EXPECT_NE(e.find(csv.string()), std::string::npos) << e;
  }
  EXPECT_NE(error_of([&] { open_for_write(csv, O_CREAT | O_APPEND); }).find("symbolic link"), std::string::npos);
  EXPECT_TRUE(outside.untouched());
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(error_of([&] { open_for_write(fifo, O_CREAT | O_APPEND); }).find("FIFO"), std::string::npos);
}

TEST_F(AtomicFile, ReadersRefuseAFifoInsteadOfBlocking) {
  const fs::path fifo = dir_ / "latest.ckpt";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);  // no writer: a blocking open would never return
  std::string e = error_of([&] { read_file(fifo); });
  EXPECT_NE(e.find("a FIFO, not a regular file"), std::string::npos) << e;
  e = error_of([&] { Archive::load(fifo); });
  EXPECT_NE(e.find("a FIFO"), std::string::npos) << e;
  EXPECT_NE(e.find(fifo.string()), std::string::npos) << e;
  EXPECT_NE(error_of([&] { read_file("/dev/zero"); }).find("a device"), std::string::npos);
  EXPECT_NE(error_of([&] { flatten_toml_file(fifo); }).find("FIFO"), std::string::npos);
}

// ---- archives ---------------------------------------------------------------------------------

TEST(Crc32, MatchesZlib) {
  // The standard check value of CRC-32/ISO-HDLC (zlib's crc32), and chaining over pieces.
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32("", 0), 0u);
  std::string text = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(crc32(text.data(), text.size()), 0x414FA339u);
  for (size_t split = 0; split <= text.size(); ++split)
    EXPECT_EQ(crc32(text.data() + split, text.size() - split, crc32(text.data(), split)),
              0x414FA339u);
}

using ArchiveTest = ExpTest;

Archive sample_archive() {
  Archive a;
  const float f[] = {1.5f, -2.25f, 3.0e-8f};
  const double d[] = {0.1, -1e300};
  const int64_t i[] = {-1, INT64_MAX, INT64_MIN};
  const uint64_t u[] = {UINT64_MAX, 7};
  a.put_floats("actor/w", f, 3);
  a.put_doubles("critic/b", d, 2);
  a.put_i64s("replay/idx", i, 3);
  a.put_u64s("rng", u, 2);
  a.put_string("env", "ant-maze");
  a.put_string("empty", "");
  a.put_scalar<int32_t>("step", 125000);
  a.put_scalar<double>("lr", 3e-4);
  a.put_scalar<bool>("done", true);
  std::vector<char>& blob = a.put_raw("raw", 1000);
  for (size_t k = 0; k < blob.size(); ++k) blob[k] = static_cast<char>(k * 7);
  return a;
}

TEST_F(ArchiveTest, RoundTripsEveryType) {
  fs::path p = dir_ / "ck.bin";
  sample_archive().save(p);
  Archive a = Archive::load(p);
  EXPECT_EQ(a.size(), 10u);
  EXPECT_EQ(a.floats("actor/w"), (std::vector<float>{1.5f, -2.25f, 3.0e-8f}));
  EXPECT_EQ(a.doubles("critic/b"), (std::vector<double>{0.1, -1e300}));
  EXPECT_EQ(a.i64s("replay/idx"), (std::vector<int64_t>{-1, INT64_MAX, INT64_MIN}));
  EXPECT_EQ(a.u64s("rng"), (std::vector<uint64_t>{UINT64_MAX, 7}));
  EXPECT_EQ(a.string("env"), "ant-maze");
  EXPECT_EQ(a.string("empty"), "");
  EXPECT_EQ(a.scalar<int32_t>("step"), 125000);
  EXPECT_EQ(a.scalar<double>("lr"), 3e-4);
  EXPECT_TRUE(a.scalar<bool>("done"));
  ASSERT_EQ(a.raw("raw").size(), 1000u);
  EXPECT_EQ(a.raw("raw")[999], static_cast<char>(999 * 7));
  float out[3];
  a.get_floats("actor/w", out, 3);
  EXPECT_EQ(out[1], -2.25f);
  EXPECT_TRUE(a.has("rng"));
  EXPECT_FALSE(a.has("missing"));
  EXPECT_EQ(a.keys().front(), "actor/w");  // sorted
}

TEST_F(ArchiveTest, PutReplacesAnEntry) {
  Archive a;
  a.put_scalar<int64_t>("k", 1);
  a.put_string("k", "now a string");
  EXPECT_EQ(a.size(), 1u);
  EXPECT_EQ(a.string("k"), "now a string");
}

TEST_F(ArchiveTest, EmptyArchiveRoundTrips) {
  fs::path p = dir_ / "empty.bin";
  Archive().save(p);
  EXPECT_EQ(fs::file_size(p), 24u);  // magic, version, count, CRC
  EXPECT_EQ(Archive::load(p).size(), 0u);
}

TEST_F(ArchiveTest, FileFormatIsAsDocumented) {
  fs::path p = dir_ / "one.bin";
  Archive a;
  a.put_string("ab", "xyz");
  a.save(p);
  std::string bytes = read_file(p);
  std::string body = std::string("LESSONCK") + std::string("\1\0\0\0", 4) +
                     std::string("\1\0\0\0\0\0\0\0", 8) + std::string("\2\0\0\0", 4) + "ab" +
                     std::string("\3\0\0\0\0\0\0\0", 8) + "xyz";
  ASSERT_EQ(bytes.size(), body.size() + 4);
  EXPECT_EQ(bytes.substr(0, body.size()), body);
  uint32_t crc = crc32(body.data(), body.size());
  EXPECT_EQ(bytes.substr(body.size()), std::string(reinterpret_cast<const char*>(&crc), 4));
}

TEST_F(ArchiveTest, MissingKeyAndWrongSizeNameTheKey) {
  fs::path p = dir_ / "ck.bin";
  sample_archive().save(p);
  Archive a = Archive::load(p);
  std::string missing = error_of([&] { a.floats("actor/v"); });
  EXPECT_NE(missing.find("'actor/v'"), std::string::npos) << missing;
  EXPECT_NE(missing.find(p.string()), std::string::npos) << missing;
  float four[4];
  std::string size = error_of([&] { a.get_floats("actor/w", four, 4); });
  EXPECT_NE(size.find("'actor/w'"), std::string::npos) << size;
  EXPECT_NE(size.find("12 bytes"), std::string::npos) << size;
  EXPECT_NE(error_of([&] { a.scalar<int64_t>("step"); }).find("'step'"), std::string::npos);
  EXPECT_NE(error_of([&] { a.i64s("step"); }).find("'step'"), std::string::npos);  // 4 % 8
  EXPECT_NE(error_of([&] { Archive().raw("x"); }).find("'x'"), std::string::npos);
}

TEST_F(ArchiveTest, EveryFlippedByteIsDetected) {
  fs::path good = dir_ / "ck.bin";
  Archive a;
  const double d[] = {1, 2, 3};
  a.put_doubles("d", d, 3);
  a.put_string("s", "hello");
  a.save(good);
  std::string bytes = read_file(good);
  fs::path bad = dir_ / "bad.bin";
  for (size_t i = 0; i < bytes.size(); ++i) {
    std::string flipped = bytes;
    flipped[i] ^= 0x10;
    write_file_atomic(bad, flipped);
    std::string e = error_of([&] { Archive::load(bad); });
    EXPECT_NE(e.find(bad.string()), std::string::npos) << "byte " << i << ": '" << e << "'";
  }
  // A flip inside a blob is caught by the checksum in particular.
  std::string flipped = bytes;
  flipped[bytes.size() - 6] ^= 1;
  write_file_atomic(bad, flipped);
  EXPECT_NE(error_of([&] { Archive::load(bad); }).find("CRC"), std::string::npos);
}

TEST_F(ArchiveTest, EveryTruncationIsDetected) {
  fs::path good = dir_ / "ck.bin";
  sample_archive().save(good);
  std::string bytes = read_file(good);
  fs::path bad = dir_ / "short.bin";
  for (size_t n = 0; n < bytes.size(); n += (n < 64 ? 1 : 97)) {
    write_file_atomic(bad, std::string_view(bytes).substr(0, n));
    std::string e = error_of([&] { Archive::load(bad); });
    EXPECT_NE(e.find(bad.string()), std::string::npos) << "length " << n << ": '" << e << "'";
  }
  write_file_atomic(bad, bytes + "x");  // and a byte too many
  EXPECT_NE(error_of([&] { Archive::load(bad); }).find(bad.string()), std::string::npos);
}

TEST_F(ArchiveTest, CorruptLengthIsRefusedWithoutAllocating) {
  fs::path p = dir_ / "ck.bin";
  Archive a;
  a.put_string("k", "v");
  a.save(p);
  std::string bytes = read_file(p);
  bytes.replace(8 + 4 + 8 + 4 + 1, 8, std::string(8, '\x7f'));  // the blob length: ~9e18
  write_file_atomic(p, bytes);
  std::string e = error_of([&] { Archive::load(p); });
  EXPECT_NE(e.find("'k'"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated or corrupt"), std::string::npos) << e;
}

TEST_F(ArchiveTest, NotACheckpoint) {
  fs::path p = dir_ / "notes.txt";
  write_file_atomic(p, "just some text, long enough to hold a header");
  EXPECT_NE(error_of([&] { Archive::load(p); }).find("bad magic"), std::string::npos);
  EXPECT_NE(error_of([&] { Archive::load(dir_ / "none.bin"); }).find("none.bin"),
            std::string::npos);
}

// ---- CSV --------------------------------------------------------------------------------------

using Csv = ExpTest;

TEST_F(Csv, WritesHeaderAndRowsAndResumes) {
  fs::path p = dir_ / "log.csv";
  {
    CsvWriter w(p, {"step", "return"}, false);
    w.row({"1", "-3.5"});
    // Flushed per row: readable while the writer is still open.
    EXPECT_EQ(read_file(p), "step,return\n1,-3.5\n");
  }
  {
    CsvWriter w(p, {"step", "return"}, true);
    w.row({"2", "-1"});
  }
  EXPECT_EQ(read_csv(p), (std::vector<std::vector<std::string>>{
                             {"step", "return"}, {"1", "-3.5"}, {"2", "-1"}}));
  CsvWriter fresh(p, {"step", "return"}, false);  // not resuming: truncated
  EXPECT_EQ(read_file(p), "step,return\n");
}

TEST_F(Csv, ResumeChecksTheHeader) {
  fs::path p = dir_ / "log.csv";
  { CsvWriter w(p, {"step", "return"}, false); }
  std::string e = error_of([&] { CsvWriter w(p, {"step", "success"}, true); });
  EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  EXPECT_NE(e.find("step,return"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { CsvWriter w(p, {"step"}, true); }), "");
  EXPECT_EQ(read_file(p), "step,return\n");  // a failed resume leaves the file alone
}

TEST_F(Csv, ResumeStartsAMissingFileAndCutsATornRow) {
  fs::path p = dir_ / "log.csv";
  {
    CsvWriter w(p, {"a", "b"}, true);
    w.row({"1", "2"});
  }
  EXPECT_EQ(read_file(p), "a,b\n1,2\n");
  write_file_atomic(p, "a,b\n1,2\n3,");  // a crash in the middle of a row
  {
    CsvWriter w(p, {"a", "b"}, true);
    w.row({"5", "6"});
  }
  EXPECT_EQ(read_file(p), "a,b\n1,2\n5,6\n");
  write_file_atomic(p, "a,b");  // a crash just before the header's newline
  {
    CsvWriter w(p, {"a", "b"}, true);
    w.row({"7", "8"});
  }
  EXPECT_EQ(read_file(p), "a,b\n7,8\n");
}

TEST_F(Csv, RowChecksItsValues) {
  fs::path p = dir_ / "log.csv";
  CsvWriter w(p, {"a", "b"}, false);
  EXPECT_NE(error_of([&] { w.row({"1"}); }).find("1 values for 2 columns"), std::string::npos);
  EXPECT_NE(error_of([&] { w.row({"1", "x,y"}); }).find("'b'"), std::string::npos);
  EXPECT_NE(error_of([&] { w.row({"1", "x\ny"}); }), "");
  EXPECT_EQ(read_file(p), "a,b\n");
}

TEST_F(Csv, TruncateKeepsTheChosenRows) {
  fs::path p = dir_ / "log.csv";
  write_file_atomic(p, "step,return\n1000,-5\n2000,-4\n3000,-3\n4000,-2\n2500");  // torn: dropped
  truncate_csv_rows(p,
                    [](const std::vector<std::string>& row) { return std::stol(row[0]) <= 3000; });
  EXPECT_EQ(read_file(p), "step,return\n1000,-5\n2000,-4\n3000,-3\n");
  truncate_csv_rows(p, [](const std::vector<std::string>& row) { return row[1] != "-4"; });
  EXPECT_EQ(read_file(p), "step,return\n1000,-5\n3000,-3\n");
  truncate_csv_rows(p, [](const std::vector<std::string>&) { return false; });
  EXPECT_EQ(read_file(p), "step,return\n");
  EXPECT_NE(error_of([&] { truncate_csv_rows(dir_ / "none.csv", nullptr); }).find("none.csv"),
            std::string::npos);
}

TEST_F(Csv, TruncateNamesADamagedRowAndWritesNothing) {
  fs::path p = dir_ / "log.csv";
  const std::string text = "step,return\n1000,-5\n2000\n3000,-3\n";
  write_file_atomic(p, text);
  const std::string e = error_of([&] { truncate_csv_rows(p, [](const auto&) { return true; }); });
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(e.find("1 fields under a header of 2"), std::string::npos) << e;
  EXPECT_EQ(read_file(p), text);  // nothing dropped, nothing rewritten
}

TEST_F(Csv, CheckHeaderNamesBoth) {
  fs::path p = dir_ / "log.csv";
  write_file_atomic(p, "bogus,step,return\n1,2,3\n");
  const std::string e = error_of([&] { check_csv_header(p, {"step", "return"}); });
  EXPECT_NE(e.find("'bogus,step,return'"), std::string::npos) << e;
  EXPECT_NE(e.find("'step,return'"), std::string::npos) << e;
  EXPECT_EQ(error_of([&] { check_csv_header(p, {"bogus", "step", "return"}); }), "");
}

TEST_F(Csv, TableReadsNumbersAndNamesWhatIsWrong) {
  fs::path p = dir_ / "eval.csv";
  write_file_atomic(p, "episode,hard_success\n0,0.25\n50,nan\n100,1\n150,0.");  // torn tail
  const CsvTable t(p);
  ASSERT_EQ(t.rows(), 3u);
  const size_t hard = t.column("hard_success");
  EXPECT_EQ(t.integer(2, t.column("episode")), 100);
  EXPECT_DOUBLE_EQ(t.number(0, hard), 0.25);
  EXPECT_TRUE(std::isnan(t.number(1, hard)));
  std::string e = error_of([&] { t.column("coverage"); });
  EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  EXPECT_NE(e.find("'coverage'"), std::string::npos) << e;

  write_file_atomic(p, "episode,hard_success\n0,0.25\n50,0.5x\n100,1\n");
  const CsvTable bad(p);
  e = error_of([&] { bad.number(1, 1); });
  EXPECT_NE(e.find("line 3 column 'hard_success': '0.5x' is not a number"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { bad.integer(0, 1); }).find("'0.25' is not an integer"), std::string::npos);
  EXPECT_NE(error_of([&] { bad.number(1, 7); }), "");  // past the columns: an error, not a read
  // A short line that is not the last was not torn by a crash: the file is damaged.
  write_file_atomic(p, "episode,hard_success\n0\n50,0.5\n");
  e = error_of([&] { CsvTable t2(p); });
  EXPECT_NE(e.find("line 2: 1 fields under a header of 2"), std::string::npos) << e;
  write_file_atomic(p, "");
  EXPECT_EQ(CsvTable(p).rows(), 0u);
  EXPECT_NE(error_of([&] { parse_integer("", "here"); }).find("here: '' is not an integer"),
            std::string::npos);
}

TEST(CsvFormat, FmtNum) {
  EXPECT_EQ(fmt_num(125000.0), "125000");
  EXPECT_EQ(fmt_num(-3.0), "-3");
  EXPECT_EQ(fmt_num(0.0), "0");
  EXPECT_EQ(fmt_num(0.1), "0.1");
  EXPECT_EQ(fmt_num(-2.5), "-2.5");
  EXPECT_EQ(fmt_num(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(std::stod(fmt_num(1.0 / 3.0)), 1.0 / 3.0);
  EXPECT_EQ(fmt_num(1e-7), "1e-07");
  EXPECT_EQ(fmt_num(1e300), "1e+300");
  EXPECT_EQ(fmt_num(NAN), "nan");
}

// ---- TOML configs -----------------------------------------------------------------------------

constexpr const char* kDoc = R"(# a run config
seed = 3
name = "ant maze, long"

[env]
name = "ant-maze"
max_episode_steps = 500
reset_noise_scale = 0.1
ant_collision_revert = false

[agent.lesson]
lr = 3e-4
embed = [2, 4.5, 8]
tags = ["x", "y"]
slow = { weight = 1.0, on = true }

[agent]
batch = 256
)";

TEST(TomlConfig, FlattensNestedDocumentInDocumentOrder) {
  FlatConfig flat = flatten_toml_string(kDoc, "run.toml");
  FlatConfig want = {
      {"seed", "3"},
      {"name", "ant maze, long"},
      {"env.name", "ant-maze"},
      {"env.max_episode_steps", "500"},
      {"env.reset_noise_scale", "0.1"},
      {"env.ant_collision_revert", "false"},
      {"agent.lesson.lr", "0.0003"},
      {"agent.lesson.embed", "2,4.5,8"},
      {"agent.lesson.tags", "x,y"},
      {"agent.lesson.slow.weight", "1"},
      {"agent.lesson.slow.on", "true"},
      {"agent.batch", "256"},
  };
  EXPECT_EQ(flat, want);
}

TEST(TomlConfig, FloatsParseBackExactly) {
  FlatConfig flat = flatten_toml_string("a = 0.1\nb = 1e-300\nc = 0.30000000000000004\n", "x");
  EXPECT_EQ(std::stod(flat[0].second), 0.1);
  EXPECT_EQ(std::stod(flat[1].second), 1e-300);
  EXPECT_EQ(flat[2].second, "0.30000000000000004");
}

TEST(TomlConfig, ParseErrorNamesSourceLineAndColumn) {
  std::string e = error_of<ConfigError>(
      [] { flatten_toml_string("a = 1\n[s]\nb = = 2\n", "configs/run.toml"); });
  EXPECT_NE(e.find("configs/run.toml:3:"), std::string::npos) << e;
  EXPECT_GT(e.size(), std::string("configs/run.toml:3:5: ").size()) << e;  // has a description
  std::string dup = error_of<ConfigError>([] { flatten_toml_string("a = 1\na = 2\n", "d.toml"); });
  EXPECT_NE(dup.find("d.toml:2:"), std::string::npos) << dup;
}

TEST(TomlConfig, UnsupportedValuesAndMissingFileAreConfigErrors) {
  std::string e =
      error_of<ConfigError>([] { flatten_toml_string("[[runs]]\nseed = 1\n", "r.toml"); });
  EXPECT_NE(e.find("'runs'"), std::string::npos) << e;
  EXPECT_NE(error_of<ConfigError>([] {
              flatten_toml_string("m = [[1], [2]]\n", "r.toml");
            }).find("r.toml:1:"),
            std::string::npos);
  EXPECT_NE(error_of<ConfigError>([] {
              flatten_toml_file("/nonexistent/run.toml");
            }).find("/nonexistent/run.toml"),
            std::string::npos);
}

TEST(TomlConfig, DeepNestingLongKeysAndHugeArraysAreNamedErrorsNotCrashes) {
  // 30,000 levels in a table header: the recursion that flattened it overflowed the stack.
  std::string deep = "[";
  for (int i = 0; i < 30000; ++i) deep += "a.";
  deep += "b]\nx = 1\n";
  std::string e = error_of<ConfigError>([&] { flatten_toml_string(deep, "deep.toml"); });
  EXPECT_NE(e.find("deep.toml:1:"), std::string::npos) << e;
  EXPECT_NE(e.find("nested more than 64 deep"), std::string::npos) << e;
  // The same depth in a dotted key, and in inline tables.
  std::string dotted;
  for (int i = 0; i < 30000; ++i) dotted += "a.";
  dotted += "b = 1\n";
  EXPECT_NE(error_of<ConfigError>([&] { flatten_toml_string(dotted, "d.toml"); }), "");
  std::string inline_tables = "x = ";
  for (int i = 0; i < 30000; ++i) inline_tables += "{a = ";
  inline_tables += "1" + std::string(30000, '}') + "\n";
  EXPECT_NE(error_of<ConfigError>([&] { flatten_toml_string(inline_tables, "i.toml"); }), "");
  std::string nested_arrays = "x = " + std::string(30000, '[') + std::string(30000, ']') + "\n";
  EXPECT_NE(error_of<ConfigError>([&] { flatten_toml_string(nested_arrays, "n.toml"); }), "");
  // 64 levels is the bound: 63 pass.
  std::string ok = "[";
  for (int i = 0; i < 62; ++i) ok += "a.";
  ok += "b]\nx = 1\n";
  EXPECT_EQ(flatten_toml_string(ok, "ok.toml").size(), 1u);
  e = error_of<ConfigError>([] { flatten_toml_string(std::string(100000, 'k') + " = 1\n", "k.toml"); });
  EXPECT_NE(e.find("at most 256"), std::string::npos) << e;
  std::string huge = "x = [";
  for (int i = 0; i < 200000; ++i) huge += "1,";
  huge += "1]\n";
  EXPECT_NE(error_of<ConfigError>([&] { flatten_toml_string(huge, "h.toml"); }).find("at most 4096"), std::string::npos);
}

using TomlFile = ExpTest;

TEST_F(TomlFile, ToTomlRoundTrips) {
  FlatConfig flat = flatten_toml_string(kDoc, "run.toml");
  std::vector<std::string> strings = {"name", "env.name", "agent.lesson.tags"};
  std::string text = to_toml(flat, strings);
  fs::path p = dir_ / "resolved.toml";
  write_file_atomic(p, text);
  EXPECT_EQ(flatten_toml_file(p), flat) << text;
  // Written twice, identically.
  EXPECT_EQ(to_toml(flatten_toml_file(p), strings), text);
}

TEST(TomlConfig, ToTomlQuotesStringsAndKeys) {
  FlatConfig flat = {{"top", "1"},
                     {"s.path", "C:\\runs \"x\"\n"},
                     {"s.looks_numeric", "123"},
                     {"s.empty_list", ""},
                     {"odd key.x", "true"}};
  std::string text = to_toml(flat, {"s.path", "s.looks_numeric"});
  EXPECT_NE(text.find("looks_numeric = \"123\""), std::string::npos) << text;
  EXPECT_NE(text.find("[\"odd key\"]"), std::string::npos) << text;
  EXPECT_EQ(flatten_toml_string(text, "t"), flat) << text;
}

TEST(TomlConfig, ToTomlRefusesAnUnquotedString) {
  std::string e = error_of<ConfigError>([] { to_toml({{"env.name", "ant-maze"}}, {}); });
  EXPECT_NE(e.find("name = ant-maze"), std::string::npos) << e;
}

// ---- progress ---------------------------------------------------------------------------------

TEST(Progress, FormatEta) {
  EXPECT_EQ(format_eta(0), "0s");
  EXPECT_EQ(format_eta(12.4), "12s");
  EXPECT_EQ(format_eta(59.6), "1m00s");
  EXPECT_EQ(format_eta(35 * 60 + 24), "35m24s");
  EXPECT_EQ(format_eta(3599.4), "59m59s");
  EXPECT_EQ(format_eta(3600), "1h00m");
  EXPECT_EQ(format_eta(3600 + 2 * 60 + 59), "1h02m");
  EXPECT_EQ(format_eta(100 * 3600 + 5 * 60), "100h05m");
  EXPECT_EQ(format_eta(-1), "--");
  EXPECT_EQ(format_eta(NAN), "--");
  EXPECT_EQ(format_eta(INFINITY), "--");
}

TEST(Progress, FormatLine) {
  EXPECT_EQ(format_progress(125000, 1000000, 412.0, 0.3),
            "steps 125000/1000000 (12.5%)  412 steps/s  ETA 35m24s  hard success 0.30");
  EXPECT_EQ(format_progress(0, 1000, 0, NAN), "steps 0/1000 (0.0%)  0 steps/s  ETA --");
}

// Everything written to a temporary FILE*.
std::string contents(std::FILE* f) {
  std::fflush(f);
  std::string out(static_cast<size_t>(std::ftell(f)), '\0');
  std::rewind(f);
  out.resize(std::fread(out.data(), 1, out.size(), f));
  return out;
}

TEST(Progress, LogModePrintsFullLinesRarely) {
  std::FILE* f = std::tmpfile();
  {
    ProgressLine p(f, false);
    p.update(10, 100, 5, NAN);
    p.update(20, 100, 5, NAN);  // within 30 s: held back
    EXPECT_EQ(contents(f), "steps 10/100 (10.0%)  5 steps/s  ETA 18s\n");
    std::fseek(f, 0, SEEK_END);
    p.finish();  // prints the held line
  }
  EXPECT_EQ(contents(f),
            "steps 10/100 (10.0%)  5 steps/s  ETA 18s\nsteps 20/100 (20.0%)  5 steps/s  ETA 16s\n");
  std::fclose(f);
}

TEST(Progress, TtyModeRewritesTheLine) {
  std::FILE* f = std::tmpfile();
  {
    ProgressLine p(f, true);
    p.update(100, 1000, 1, 0.5);
    p.update(200, 1000, 1, NAN);  // within 0.5 s: held back
    p.finish();
  }
  std::string a = "steps 100/1000 (10.0%)  1 steps/s  ETA 15m00s  hard success 0.50";
  std::string b = "steps 200/1000 (20.0%)  1 steps/s  ETA 13m20s";
  // The shorter second line blanks out the first one's tail.
  EXPECT_EQ(contents(f), "\r" + a + "\r" + b + std::string(a.size() - b.size(), ' ') + "\n");
  std::fclose(f);
}

// ---- TensorBoard event files ------------------------------------------------------------------

using Events = ExpTest;

TEST(TensorBoard, Crc32cKnownValues) {
  // The CRC-32C check value, and the iSCSI test vector of 32 zero bytes.
  EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);
  const std::vector<unsigned char> zeros(32, 0);
  EXPECT_EQ(crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);
}

TEST(TensorBoard, EventsParseBackWithValidCrcs) {
  const fs::path dir = fs::temp_directory_path() / ("lesson_tb_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::path file;
  {
    EventWriter w(dir);
    w.add_scalar("eval/hard_success", 0.25, 25000);
    w.add_scalar("train/phi_loss", 1.5, 500);
    w.add_scalar("train/phi_loss", -3.0, 1000);
    file = w.path();
  }
  EXPECT_TRUE(file.filename().string().starts_with("events.out.tfevents."));
  const auto events = read_scalar_events(file);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].tag, "eval/hard_success");
  EXPECT_EQ(events[0].step, 25000);
  EXPECT_FLOAT_EQ(events[0].value, 0.25f);
  EXPECT_EQ(events[2].step, 1000);
  EXPECT_FLOAT_EQ(events[2].value, -3.0f);
  // One flipped byte in the last record's payload is caught by its CRC.
  std::string bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  bytes[bytes.size() - 8] ^= 0x40;
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
  EXPECT_THROW(read_scalar_events(file), std::runtime_error);
  fs::remove_all(dir);
}

TEST_F(Events, TruncateDropsStepsPastTheCheckpointAndATornTail) {
  fs::path file;
  {
    EventWriter w(dir_);
    for (int64_t step : {1000, 2000, 3000, 4000}) {
      w.add_scalar("train/return", -static_cast<double>(step), step);
      w.add_scalar("eval/hard_success", step / 4000.0, step);
    }
    file = w.path();
  }
  EXPECT_EQ(event_files(dir_), std::vector<fs::path>{file});
  const std::string whole = read_file(file);
  write_file_atomic(file, whole + whole.substr(0, 30));  // a kill in the middle of a record
  EXPECT_THROW(read_scalar_events(file), std::runtime_error);

  EXPECT_EQ(truncate_events(file, 2000), 5u);  // four scalars past step 2000 and the torn tail
  const std::vector<ScalarEvent> kept = read_scalar_events(file);
  ASSERT_EQ(kept.size(), 4u);
  EXPECT_EQ(kept[3].step, 2000);
  EXPECT_EQ(kept[3].tag, "eval/hard_success");
  EXPECT_FLOAT_EQ(kept[3].value, 0.5f);
  const std::string after = read_file(file);
  EXPECT_EQ(after, whole.substr(0, after.size()));  // the same bytes, file_version record first
  EXPECT_EQ(truncate_events(file, 2000), 0u);       // nothing more to drop
  EXPECT_EQ(read_file(file), after);
  EXPECT_EQ(truncate_events(file, 0), 4u);
  EXPECT_TRUE(read_scalar_events(file).empty());
  EXPECT_FALSE(read_file(file).empty());  // the file_version record stays
}

// A record's columns are fixed at birth: counts start at their fallback, means follow the
// running-mean rule, and a name no column declares is an error that names it.
TEST(Record, ColumnsAreFixedAndAnUndeclaredNameIsNamed) {
  Record r(std::make_shared<const LogColumns>(LogColumns{{"loss"}, {"updates", 0}}));
  EXPECT_TRUE(std::isnan(r.get("loss")));
  EXPECT_EQ(r.get("updates"), 0.0);
  for (double v : {2.0, 4.0, 9.0}) {  // mean of 2, 4, 9 = 5
    r.average("loss", v, r.get("updates"));
    r.add("updates", 1);
  }
  EXPECT_DOUBLE_EQ(r.get("loss"), 5.0);
  EXPECT_EQ(r.get("updates"), 3.0);
  EXPECT_EQ(r.names(), (std::vector<std::string>{"loss", "updates"}));
  EXPECT_FALSE(r.has("count_prob"));
  try {
    r.set("count_prob", 0.5);
    FAIL() << "an undeclared column was written";
  } catch (const std::logic_error& e) {
    EXPECT_NE(std::string(e.what()).find("no column 'count_prob'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(concat_columns({{"loss"}}, {{"loss"}}), std::logic_error);
  EXPECT_EQ(concat_columns({{"a"}}, {{"b", 0}}).back().name, "b");
}

}  // namespace
}  // namespace lesson::io

