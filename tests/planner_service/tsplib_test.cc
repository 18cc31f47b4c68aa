// Tests of the TSPLIB ATSP reader (planner_service/tsp/tsplib.h): the shared
// instances and their optima, and clear errors for missing files, bad
// headers and wrong weight counts.
#include "planner_service/tsp/tsplib.h"

#include <filesystem>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace predrecon::planner {
namespace {

using ::testing::HasSubstr;

constexpr char kTiny[] =
    "NAME: tiny\n"
    "TYPE: ATSP\n"
    "COMMENT: three nodes\n"
    "DIMENSION: 3\n"
    "EDGE_WEIGHT_TYPE: EXPLICIT\n"
    "EDGE_WEIGHT_FORMAT: FULL_MATRIX \n"
    "EDGE_WEIGHT_SECTION\n"
    " 9999 1 2\n"
    " 3 9999\n"
    " 4 5 6 9999\n"
    "EOF\n";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

void ExpectInvalid(const std::string& text, const std::string& message_part) {
  absl::StatusOr<TsplibInstance> parsed = ParseTsplibAtsp(text, "x.atsp");
  ASSERT_FALSE(parsed.ok()) << "accepted:\n" << text;
  EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(parsed.status().message()), HasSubstr(message_part));
  EXPECT_THAT(std::string(parsed.status().message()), HasSubstr("x.atsp"));
}

TEST(TsplibParseTest, ReadsAFullMatrix) {
  absl::StatusOr<TsplibInstance> parsed = ParseTsplibAtsp(kTiny);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->name, "tiny");
  EXPECT_EQ(parsed->comment, "three nodes");
  ASSERT_EQ(parsed->costs.rows(), 3);
  ASSERT_EQ(parsed->costs.cols(), 3);
  // Row = from, column = to; line breaks inside the section do not matter.
  EXPECT_EQ(parsed->costs(0, 1), 1);
  EXPECT_EQ(parsed->costs(0, 2), 2);
  EXPECT_EQ(parsed->costs(1, 0), 3);
  EXPECT_EQ(parsed->costs(1, 2), 4);
  EXPECT_EQ(parsed->costs(2, 1), 6);
  EXPECT_EQ(parsed->costs(2, 2), 9999);
}

TEST(TsplibParseTest, SpacesAroundTheColonAndNoEof) {
  std::string text = Replace(kTiny, "DIMENSION: 3", "DIMENSION : 3");
  text = Replace(text, "EOF\n", "");
  absl::StatusOr<TsplibInstance> parsed = ParseTsplibAtsp(text);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->costs(2, 0), 5);
}

TEST(TsplibParseTest, BadHeaders) {
  ExpectInvalid(Replace(kTiny, "TYPE: ATSP", "TYPE: TSP"), "TYPE must be ATSP");
  ExpectInvalid(Replace(kTiny, "EDGE_WEIGHT_TYPE: EXPLICIT", "EDGE_WEIGHT_TYPE: EUC_2D"), "EDGE_WEIGHT_TYPE");
  ExpectInvalid(Replace(kTiny, "FULL_MATRIX", "UPPER_ROW"), "EDGE_WEIGHT_FORMAT");
  ExpectInvalid(Replace(kTiny, "DIMENSION: 3\n", ""), "no DIMENSION");
  ExpectInvalid(Replace(kTiny, "DIMENSION: 3", "DIMENSION: three"), "DIMENSION must be an integer");
  ExpectInvalid(Replace(kTiny, "DIMENSION: 3", "DIMENSION: 0"), "DIMENSION must be an integer");
  ExpectInvalid(Replace(kTiny, "EDGE_WEIGHT_SECTION\n", ""), "x.atsp:7: header line");
  ExpectInvalid(Replace(kTiny, "COMMENT: three nodes", "just words"), "x.atsp:3: header line");
  ExpectInvalid("NAME: x\nTYPE: ATSP\n", "no EDGE_WEIGHT_SECTION");
}

TEST(TsplibParseTest, WrongWeightCounts) {
  ExpectInvalid(Replace(kTiny, " 4 5 6 9999\n", " 4 5 6\n"), "expected 9 edge weights for DIMENSION 3, found 8");
  ExpectInvalid(Replace(kTiny, " 4 5 6 9999\n", " 4 5 6 9999 7\n"), "x.atsp:10: more than 9 edge weights");
  ExpectInvalid(Replace(kTiny, " 3 9999\n", " 3 x9\n"), "x.atsp:9: edge weight 'x9'");
  ExpectInvalid(Replace(kTiny, " 3 9999\n", " 3 inf\n"), "not a finite number");
}

TEST(TsplibReadTest, MissingFileIsNotFound) {
  EXPECT_EQ(ReadTsplibAtsp("/nonexistent/none.atsp").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ReadTsplibOptima("/nonexistent/OPTIMA.txt").status().code(), absl::StatusCode::kNotFound);
}

TEST(TsplibReadTest, SharedInstancesAndOptima) {
  const std::string dir = PREDRECON_TSPLIB_DIR;
  if (!std::filesystem::exists(dir + "/OPTIMA.txt")) GTEST_SKIP() << "no TSPLIB data in " << dir;
  absl::StatusOr<std::map<std::string, double>> optima = ReadTsplibOptima(dir + "/OPTIMA.txt");
  ASSERT_TRUE(optima.ok()) << optima.status();
  EXPECT_EQ(optima->at("br17"), 39);
  EXPECT_EQ(optima->at("ftv170"), 2755);

  absl::StatusOr<TsplibInstance> br17 = ReadTsplibAtsp(dir + "/br17.atsp");
  ASSERT_TRUE(br17.ok()) << br17.status();
  EXPECT_EQ(br17->name, "br17");
  EXPECT_EQ(br17->costs.rows(), 17);
  EXPECT_EQ(br17->costs(0, 0), 9999);
  EXPECT_EQ(br17->costs(0, 1), 3);
  EXPECT_EQ(br17->costs(1, 0), 3);
  EXPECT_EQ(br17->costs(0, 3), 48);

  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".atsp") continue;
    absl::StatusOr<TsplibInstance> instance = ReadTsplibAtsp(entry.path().string());
    ASSERT_TRUE(instance.ok()) << instance.status();
    EXPECT_EQ(instance->name, entry.path().stem().string());
    EXPECT_GT(instance->costs.rows(), 1);
    EXPECT_TRUE(optima->count(instance->name)) << instance->name;
    ++files;
  }
  EXPECT_EQ(files, static_cast<int>(optima->size()));
}

}  // namespace
}  // namespace predrecon::planner
