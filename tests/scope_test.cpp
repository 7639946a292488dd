// Scope-export readers: one fixture per vendor layout (tests/fixtures/scope, written to the
// layouts as the vendors document them), the four shared synthetic captures, and every class of
// bad input. Expected fixture values are the decimal literals in the files: from_chars rounds
// correctly, so they compare exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>

#include "scope/export.hpp"
#include "scope/readers.hpp"
#include "scope/time_base.hpp"
#include "test_support.hpp"

namespace scope_cases {  // one namespace per file: the unity build of the test program joins files

namespace fs = std::filesystem;
using namespace piezo::scope;

namespace {

const std::string kFix = std::string(PIEZO_SOURCE_DIR) + "/tests/fixtures/scope/";

std::string shared_dir() {
  const std::string d = std::string(PIEZO_SOURCE_DIR) + "/../shared/data/scope/";
  if (!fs::is_directory(d)) ADD_FAILURE() << "shared scope captures missing: expected them in " << d;
  return d;
}

// Writes `content` to a fresh file in the test's temp dir and returns its path.
std::string temp_file(const std::string& name, const std::string& content) {
  const fs::path dir = fs::path(testing::TempDir()) / "scope_test";
  fs::create_directories(dir);
  const std::string p = (dir / name).string();
  std::ofstream(p, std::ios::binary) << content;
  return p;
}

// The read fails with a one-line ReadError naming the file and `row` and containing `what`.
void expect_error(const std::string& name, const std::string& content, std::size_t row, const std::string& what,
                  Format format = Format::automatic) {
  const std::string p = temp_file(name, content);
  try {
    ReadOptions o;
    o.format = format;
    read_file(p, o);
    ADD_FAILURE() << name << ": no error, expected '" << what << "'";
  } catch (const ReadError& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.row(), row) << m;
    EXPECT_EQ(e.file(), p) << m;
    EXPECT_EQ(m.rfind(p, 0), 0u) << m;
    if (row) {
      EXPECT_NE(m.find("row " + std::to_string(row) + ":"), std::string::npos) << m;
    }
    EXPECT_NE(m.find(what), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

double mean_where(const Capture& c, const std::string& ch, double t0, double t1) {
  const auto& v = c.channel(ch).values;
  double s = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < c.time.size(); ++i)
    if (c.time[i] >= t0 && c.time[i] < t1) s += v[i], ++n;
  return n ? s / static_cast<double>(n) : NAN;
}

}  // namespace

TEST(ScopeNames, ChannelNumberInVendorSpellings) {
  EXPECT_EQ(channel_number("2"), 2);
  EXPECT_EQ(channel_number("C2"), 2);
  EXPECT_EQ(channel_number("CH2"), 2);
  EXPECT_EQ(channel_number("ch2"), 2);
  EXPECT_EQ(channel_number("CH2 [V]"), 2);
  EXPECT_EQ(channel_number("CH2(V)"), 2);
  EXPECT_EQ(channel_number("CH3:V"), 3);
  EXPECT_EQ(channel_number("Channel 4"), 4);
  EXPECT_EQ(channel_number("CHAN1"), 1);
  EXPECT_EQ(channel_number("C2--Trace"), 2);
  EXPECT_EQ(channel_number("CH12"), 12);
  EXPECT_EQ(channel_number("MATH1"), 0);
  EXPECT_EQ(channel_number("F1"), 0);
  EXPECT_EQ(channel_number("C2x"), 0);
  EXPECT_EQ(channel_number("v_piezo"), 0);
  EXPECT_EQ(channel_number("Ampl"), 0);
  EXPECT_EQ(channel_number("0"), 0);
  EXPECT_EQ(channel_number_in_file_name("dir/F0000CH2.CSV"), 2);
  EXPECT_EQ(channel_number_in_file_name("C2--Trace--00000.csv"), 2);
  EXPECT_EQ(channel_number_in_file_name("C3Trace00000.csv"), 3);
  EXPECT_EQ(channel_number_in_file_name("run1_ch4.csv"), 4);
  EXPECT_EQ(channel_number_in_file_name("c2/capture.csv"), 0);  // the directory does not count
  EXPECT_EQ(channel_number_in_file_name("French2.csv"), 0);
}

TEST(ScopeNames, FormatNames) {
  EXPECT_EQ(parse_format("Keysight"), Format::keysight);
  EXPECT_EQ(parse_format("auto"), Format::automatic);
  EXPECT_EQ(format_name(Format::tds), "tds");
  try {
    parse_format("fluke");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("plain, tek, tds, keysight, rigol, lecroy, siglent, semicolon"),
              std::string::npos)
        << e.what();
  }
}

TEST(ScopeFixtures, PlainCsvChannelsArePositional) {
  const auto c = read_file(kFix + "plain.csv");
  EXPECT_EQ(c.format, Format::plain);
  ASSERT_EQ(c.channels.size(), 4u);
  ASSERT_EQ(c.time.size(), 4u);
  EXPECT_DOUBLE_EQ(c.time[0], -0.0000008);
  EXPECT_DOUBLE_EQ(c.time[3], 0.0000004);
  EXPECT_DOUBLE_EQ(c.sample_interval, (0.0000004 + 0.0000008) / 3);
  EXPECT_EQ(c.record_length, 4u);
  EXPECT_EQ(c.channel("CH2").name, "v_piezo");  // CHn is the n-th data column
  EXPECT_EQ(&c.channel("i_piezo"), &c.channel("4"));
  EXPECT_EQ(&c.channel("I_PIEZO"), &c.channel("CH4"));
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[3], -1.25);
  EXPECT_DOUBLE_EQ(c.channel("v_piezo").values[3], 148.5);
  EXPECT_EQ(c.channel("CH4").unit, "");
}

TEST(ScopeFixtures, PlainCsvUnitsInTheHeaderAreConvertedToSi) {
  const auto c = read_file(kFix + "plain-units.csv");
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_DOUBLE_EQ(c.time[1], 0.5e-3);  // "t [ms]"
  const auto& v = c.channel("CH2");
  EXPECT_EQ(v.name, "CH2 [mV]");
  EXPECT_EQ(v.unit, "V");
  EXPECT_DOUBLE_EQ(v.values[2], 1.480);
  // A name with a channel number sets the alias; "I (A)" has none and is found by its name only.
  EXPECT_EQ(c.channel("I (A)").alias, "");
  EXPECT_EQ(c.channel("I (A)").unit, "A");
  EXPECT_EQ(c.find("CH1"), nullptr);
}

TEST(ScopeFixtures, TektronixMsoMdoCrlf) {
  const auto c = read_file(kFix + "tek-mdo.csv");
  EXPECT_EQ(c.format, Format::tek);
  EXPECT_EQ(c.model, "MDO3024");
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels[0].alias, "CH2");
  EXPECT_EQ(c.channel("CH4").unit, "A");
  EXPECT_EQ(c.channel("CH2").unit, "V");
  EXPECT_DOUBLE_EQ(c.sample_interval, 4e-7);
  ASSERT_EQ(c.time.size(), 5u);
  EXPECT_DOUBLE_EQ(c.time[4], 8.0e-7);
  EXPECT_DOUBLE_EQ(c.channel("4").values[4], -1.120);
  EXPECT_DOUBLE_EQ(c.channel("CH2(V)").values[2], 149.60);
  EXPECT_EQ(c.find("CH1"), nullptr);
}

TEST(ScopeFixtures, TektronixTdsOneFilePerChannelFormOneCapture) {
  const auto one = read_file(kFix + "F0000CH2.CSV");
  EXPECT_EQ(one.format, Format::tds);
  EXPECT_EQ(one.model, "TDS2024B");
  ASSERT_EQ(one.channels.size(), 1u);
  EXPECT_EQ(one.channels[0].name, "CH2");  // from "Source,CH2" in columns A-B
  EXPECT_DOUBLE_EQ(one.sample_interval, 4e-7);
  ASSERT_EQ(one.time.size(), 20u);  // every row carries D-E, metadata rows too
  EXPECT_DOUBLE_EQ(one.time[0], -0.0000008);
  EXPECT_DOUBLE_EQ(one.time[19], 0.0000068);
  EXPECT_DOUBLE_EQ(one.channels[0].values[6], 146.8);

  const auto caps = read_captures({kFix + "F0000CH4.CSV", kFix + "F0000CH2.CSV"});
  ASSERT_EQ(caps.size(), 1u);
  const auto& c = caps[0];
  EXPECT_EQ(c.files, (std::vector<std::string>{kFix + "F0000CH4.CSV", kFix + "F0000CH2.CSV"}));
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels[0].alias, "CH2");  // ordered by channel number
  EXPECT_EQ(c.channel("CH4").unit, "A");
  EXPECT_EQ(c.channel("CH4").file, kFix + "F0000CH4.CSV");
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[19], -0.68);
  EXPECT_DOUBLE_EQ(c.channel("CH2").values[19], 136.4);
}

TEST(ScopeFixtures, KeysightInfiniiVision) {
  const auto c = read_file(kFix + "keysight.csv");
  EXPECT_EQ(c.format, Format::keysight);
  ASSERT_EQ(c.channels.size(), 4u);
  EXPECT_EQ(c.channels[1].name, "2");
  EXPECT_EQ(c.channels[1].alias, "CH2");
  EXPECT_EQ(c.channel("C4").unit, "A");
  EXPECT_EQ(c.channel("CH1").unit, "V");
  EXPECT_DOUBLE_EQ(c.time[3], 4.0e-7);  // "+4.000000E-07"
  EXPECT_DOUBLE_EQ(c.channel("CH2").values[2], 149.6);
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[3], -0.56);
  EXPECT_DOUBLE_EQ(c.channel("CH3").values[3], 0.355469);
}

TEST(ScopeFixtures, RigolIndexColumnWithStartAndIncrement) {
  const auto c = read_file(kFix + "rigol.csv");
  EXPECT_EQ(c.format, Format::rigol);
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_DOUBLE_EQ(c.sample_interval, 4e-7);
  ASSERT_EQ(c.time.size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(c.time[i], -8e-7 + i * 4e-7);  // t = Start + index * Increment
  EXPECT_DOUBLE_EQ(c.channel("CH1").values[3], 7.45);
  EXPECT_DOUBLE_EQ(c.channel("CH2").values[2], 149.6);
  EXPECT_EQ(c.channel("CH2").unit, "V");
}

TEST(ScopeFixtures, LecroyPerChannelFilesNamedByTrace) {
  const auto caps = read_captures({kFix + "C2--Trace--00000.csv", kFix + "C4--Trace--00000.csv"});
  ASSERT_EQ(caps.size(), 1u);
  const auto& c = caps[0];
  EXPECT_EQ(c.format, Format::lecroy);
  EXPECT_EQ(c.model, "WR104Xi");
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels[0].name, "C2");
  EXPECT_EQ(c.channels[1].alias, "CH4");
  ASSERT_EQ(c.time.size(), 5u);
  EXPECT_DOUBLE_EQ(c.time[0], -8e-7);  // "-8e-007"
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[4], -1.12);
  EXPECT_DOUBLE_EQ(c.channel("C2").values[3], 148.8);
}

TEST(ScopeFixtures, LecroySeveralChannelColumns) {
  const auto c = read_file(kFix + "lecroy-multi.csv");
  EXPECT_EQ(c.format, Format::lecroy);
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels[1].alias, "CH3");
  EXPECT_DOUBLE_EQ(c.channel("CH3").values[2], 0.3555);
  EXPECT_DOUBLE_EQ(c.time[2], 4e-7);
}

TEST(ScopeFixtures, SiglentChannelFromMetadata) {
  const auto caps = read_captures({kFix + "SDS00001.csv", kFix + "SDS00002.csv"});
  ASSERT_EQ(caps.size(), 1u);
  const auto& c = caps[0];
  EXPECT_EQ(c.format, Format::siglent);
  EXPECT_EQ(c.model, "SDS1104X-E");
  ASSERT_EQ(c.channels.size(), 2u);
  EXPECT_EQ(c.channels[0].name, "CH1");  // "Vertical Units,CH1:V" in SDS00002.csv
  EXPECT_EQ(c.channels[1].name, "CH3");
  EXPECT_EQ(c.channels[1].unit, "V");
  EXPECT_DOUBLE_EQ(c.sample_interval, 4e-7);
  EXPECT_DOUBLE_EQ(c.channel("CH3").values[3], 0.355);
  EXPECT_DOUBLE_EQ(c.channel("CH1").values[3], 7.45);
  EXPECT_DOUBLE_EQ(c.time[3], 4e-7);
}

TEST(ScopeFixtures, SemicolonWithDecimalCommasCrlf) {
  const auto c = read_file(kFix + "semicolon.csv");
  EXPECT_EQ(c.format, Format::semicolon);
  ASSERT_EQ(c.channels.size(), 3u);
  EXPECT_DOUBLE_EQ(c.time[0], -0.0000008);
  EXPECT_DOUBLE_EQ(c.time[3], 0.0000004);
  EXPECT_DOUBLE_EQ(c.channel("CH1").values[3], 7.45);
  EXPECT_DOUBLE_EQ(c.channel("CH2").values[1], 149.5);
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[1], -0.02);
  EXPECT_DOUBLE_EQ(c.channel("CH4").values[2], 0.04);
}

TEST(ScopeFixtures, SemicolonAcceptsDecimalPointsToo) {
  const auto c = parse("t;a\n0.5;1.25\n1,5;+2e-3\n", "mixed.csv");
  EXPECT_EQ(c.format, Format::semicolon);
  EXPECT_DOUBLE_EQ(c.time[1], 1.5);
  EXPECT_DOUBLE_EQ(c.channel("CH1").values[0], 1.25);
  EXPECT_DOUBLE_EQ(c.channel("a").values[1], 2e-3);
}

TEST(ScopeFixtures, SingleAndMultiChannelFilesGroupInOrder) {
  const auto caps =
      read_captures({kFix + "keysight.csv", kFix + "F0000CH2.CSV", kFix + "plain.csv", kFix + "F0000CH4.CSV"});
  ASSERT_EQ(caps.size(), 3u);
  EXPECT_EQ(caps[0].format, Format::keysight);
  EXPECT_EQ(caps[1].format, Format::tds);
  EXPECT_EQ(caps[1].channels.size(), 2u);
  EXPECT_EQ(caps[2].format, Format::plain);
}

TEST(ScopeFixtures, UnknownUnitTextIsKeptAsWritten) {
  // Not a unit: kept verbatim, values not scaled (and never handed to the unit parser's search).
  const std::string junk(40, 'm');
  const auto c = parse("x-axis,1,2\nsecond,Volt," + junk + "q\n0,1,2\n1,2,3\n", "junk.csv");
  EXPECT_EQ(c.channel("CH2").unit, junk + "q");
  EXPECT_DOUBLE_EQ(c.channel("CH2").values[1], 3.0);
  EXPECT_EQ(c.channel("CH1").unit, "V");
}

TEST(ScopeFixtures, FormatOverrideSkipsDetection) {
  ReadOptions o;
  o.format = Format::plain;
  EXPECT_EQ(read_file(kFix + "plain.csv", o).channels.size(), 4u);
  // Keysight's second row read as plain data: 'second' is not a number.
  try {
    read_file(kFix + "keysight.csv", o);
    FAIL();
  } catch (const ReadError& e) {
    EXPECT_EQ(e.row(), 2u) << e.what();
    EXPECT_NE(std::string(e.what()).find("'second', expected a number"), std::string::npos) << e.what();
  }
}

TEST(ScopeFixtures, SameBytesSameCapture) {
  std::ifstream f(kFix + "semicolon.csv", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(f)), {});
  const auto a = parse(text, "a.csv"), b = parse(text, "a.csv");
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.channels[2].values, b.channels[2].values);
}

// The four shared captures (made by an independent program): 4 channels, 0.4 us, -1 ms .. 9 ms.
struct SharedCase {
  const char* file;
  Format format;
  double sensor_sign, sensor_offset;  // V_sensor = offset + sign * 8000 V/m * x
};

void PrintTo(const SharedCase& c, std::ostream* os) { *os << c.file; }

class SharedCapture : public testing::TestWithParam<SharedCase> {};

TEST_P(SharedCapture, LayoutTimeBaseAndPhysics) {
  const auto& p = GetParam();
  const std::string dir = shared_dir();
  const std::string path = dir + p.file;
  const auto c = read_file(path);
  EXPECT_EQ(c.format, p.format);
  ASSERT_EQ(c.channels.size(), 4u);
  ASSERT_EQ(c.time.size(), 25000u);
  EXPECT_NEAR(c.sample_interval, 0.4e-6, 1e-15);
  EXPECT_NEAR(c.time.front(), -1e-3, 1e-15);
  EXPECT_NEAR(c.time.back(), 9e-3 - 0.4e-6, 1e-15);
  for (int n = 1; n <= 4; ++n) EXPECT_EQ(c.channel("CH" + std::to_string(n)).alias, "CH" + std::to_string(n));

  std::string truth_path = path.substr(0, path.find(".csv"));
  for (const char* suffix : {".keysight", ".tek", ".rigol"})
    if (truth_path.size() > std::strlen(suffix) && truth_path.ends_with(suffix))
      truth_path.resize(truth_path.size() - std::strlen(suffix));
  std::ifstream tf(truth_path + ".truth.json");
  ASSERT_TRUE(tf) << truth_path << ".truth.json";
  const auto truth = nlohmann::json::parse(tf);
  EXPECT_EQ(truth["format"], std::string(format_name(p.format)));
  const double T = truth["params"]["T"], k = truth["params"]["k"], C = truth["params"]["C"];
  const double gain = truth["chain"]["sensor_gain_V_per_m"];

  // At rest before the edge: generator 7.5 V, amplifier 20 x 7.5 = 150 V, no current, and the
  // static stroke x0 = T V / k (eq. 3.4 with v' = v = 0). Tolerances: a few 8-bit LSBs.
  const double x0 = T * 150.0 / k;
  EXPECT_NEAR(mean_where(c, "CH1", -1e-3, 0.0), 7.5, 0.05);
  EXPECT_NEAR(mean_where(c, "CH2", -1e-3, 0.0), 150.0, 0.5);
  EXPECT_NEAR(mean_where(c, "CH4", -1e-3, 0.0), 0.0, 0.02);
  const double lsb = p.sensor_offset != 0.0 ? 1.0 / 32 : 2e-3;  // observed vertical steps of CH3
  EXPECT_NEAR(mean_where(c, "CH3", -1e-3, 0.0), p.sensor_offset + p.sensor_sign * gain * x0, lsb);
  // Discharged at the end.
  EXPECT_NEAR(mean_where(c, "CH2", 8e-3, 9e-3), 0.0, 0.5);
  // Charge balance: the current integrated over the edge removes q0 = C V0 + T x0 (q = C Vc + T x,
  // eq. 5.1), 9 ms after release only the decaying base vibration (1 um) is left: 3 %.
  const auto& I = c.channel("CH4").values;
  double q = 0.0;
  for (std::size_t i = 1; i < c.time.size(); ++i) q += 0.5 * (I[i] + I[i - 1]) * (c.time[i] - c.time[i - 1]);
  const double q0 = C * 150.0 + T * x0;
  EXPECT_NEAR(q, -q0, 0.03 * q0);
}

INSTANTIATE_TEST_SUITE_P(Scope, SharedCapture,
                         testing::Values(SharedCase{"ppa40l-415g-tail150us.keysight.csv", Format::keysight, 1.0, 0.0},
                                         SharedCase{"ppa40l-230g-tail150us.tek.csv", Format::tek, 1.0, 0.0},
                                         SharedCase{"ppa40l-3g-tail500us.rigol.csv", Format::rigol, -1.0, 2.5},
                                         SharedCase{"ppa40l-415g-tail1ms.csv", Format::plain, 1.0, 0.0}),
                         [](const auto& info) { return std::string(format_name(info.param.format)); });

TEST(ScopeShared, MultiChannelFilesAreOneCaptureEach) {
  const std::string dir = shared_dir();
  const auto caps = read_captures({dir + "ppa40l-415g-tail150us.keysight.csv", dir + "ppa40l-230g-tail150us.tek.csv",
                                   dir + "ppa40l-415g-tail1ms.csv"});
  ASSERT_EQ(caps.size(), 3u);
  EXPECT_EQ(caps[0].format, Format::keysight);
  EXPECT_EQ(caps[1].format, Format::tek);
  EXPECT_EQ(caps[2].format, Format::plain);
  for (const auto& c : caps) EXPECT_EQ(c.files.size(), 1u);
}

TEST(ScopeShared, VendorNamesAndMetadata) {
  const std::string dir = shared_dir();
  const auto tek = read_file(dir + "ppa40l-230g-tail150us.tek.csv");
  EXPECT_EQ(tek.model, "MSO54");
  EXPECT_EQ(tek.channels[1].name, "CH2");
  // "Vertical Units,V": one unit for four channels (CH4 is a current) is not assigned to any.
  for (const auto& ch : tek.channels) EXPECT_EQ(ch.unit, "");
  const auto ks = read_file(dir + "ppa40l-415g-tail150us.keysight.csv");
  EXPECT_EQ(ks.channels[3].name, "4");
  EXPECT_EQ(ks.channels[3].unit, "A");
  const auto plain = read_file(dir + "ppa40l-415g-tail1ms.csv");
  EXPECT_EQ(plain.channel("CH2").name, "v_piezo");
  EXPECT_EQ(plain.channel("CH3").name, "v_sensor");
}

TEST(ScopeErrors, RaggedRows) {
  expect_error("ragged.csv", "t,a,b\n0,1,2\n1,2\n", 3, "2 cells, expected 3 (ragged row)");
  expect_error("long.csv", "t,a,b\n0,1,2\n1,2,3,4\n", 3, "4 cells, expected 3 (ragged row)");
  expect_error("rigol-ragged.csv", "X,CH1,CH2,Start,Increment,\nSequence,Volt,Volt,0,1e-6\n0,1,2,\n1,2,\n", 4,
               "ragged row");
}

TEST(ScopeErrors, TimeMustIncrease) {
  expect_error("back.csv", "t,a\n0,1\n2e-6,1\n1e-6,1\n", 4, "expected increasing time");
  expect_error("dup.csv", "t,a\n0,1\n1e-6,1\n1e-6,2\n", 4, "repeats row 3, expected strictly increasing time");
  expect_error("rigol-dup.csv", "X,CH1,Start,Increment,\nSequence,Volt,0,1e-6\n0,1,\n0,2,\n", 4, "repeats row 3");
}

TEST(ScopeErrors, NanInfAndNonNumericCells) {
  expect_error("nan.csv", "t,a\n0,1\n1,nan\n", 3, "column 2 is 'nan', expected a finite number");
  expect_error("inf.csv", "t,a\n0,-inf\n1,1\n", 2, "expected a finite number");
  expect_error("huge.csv", "t,a\n0,1e999\n1,1\n", 2, "expected a finite number");
  expect_error("text.csv", "t,a\n0,1\n1,1.5V\n", 3, "column 2 is '1.5V', expected a number");
  expect_error("empty-cell.csv", "t,a,b\n0,,1\n", 2, "column 2 is empty, expected a number");
  expect_error("semi.csv", "t;a\n0;1,5\n1;1,2,3\n", 3, "column 2 is '1,2,3', expected a number (decimal comma)");
  expect_error("tds.csv", "Record Length,2,,0,1,\nSource,CH1,,1e-6,x,\n", 2, "column 5 is 'x'");
}

TEST(ScopeErrors, EmptyHeaderOnlyAndBlankLines) {
  expect_error("empty.csv", "", 0, "empty file");
  expect_error("blank.csv", "\r\n\n  \n", 0, "empty file");
  expect_error("header.csv", "time,CH1,CH2\n", 1, "header row is not followed by any data row");
  expect_error("keysight-header.csv", "x-axis,1,2\nsecond,Volt,Volt\n", 2, "not followed by any data row");
  expect_error("one.csv", "t,a\n0,1\n", 2, "only one data row, expected at least two samples");
  expect_error("gap.csv", "t,a\n0,1\n\n1,2\n", 3, "blank line inside the data");
  EXPECT_EQ(read_file(temp_file("trailing-blank.csv", "t,a\n0,1\n1,2\n\n\n")).time.size(), 2u);
}

TEST(ScopeErrors, UnknownLayoutListsWhatWasTried) {
  const std::string tried = "unknown layout (tried plain, semicolon, tek, tds, keysight, rigol, lecroy, siglent)";
  expect_error("json.csv", "{\n  \"t\": [0, 1]\n}\n", 1, tried);
  expect_error("prose.csv", "Dear user, hello\nthe data, follow\n", 1, tried);
  expect_error("numbers.csv", "0,1\n1,2\n", 1, tried + ": it holds numbers where a header row");
  expect_error("binary.csv", std::string("\x89PNG\r\n\x1a\n\0\0", 10), 1, tried);
}

TEST(ScopeErrors, WrongLayoutForTheForcedFormat) {
  const std::string ks = "x-axis,1\nsecond,Volt\n0,1\n1,2\n";
  expect_error("ks1.csv", ks, 1, "expected 'X,CH1,...,Start,Increment' (Rigol header)", Format::rigol);
  expect_error("ks2.csv", ks, 1, "(Teledyne LeCroy header)", Format::lecroy);
  expect_error("ks3.csv", ks, 4, "no 'TIME,...' header row after the metadata", Format::tek);
  expect_error("ks4.csv", ks, 1, "expected 'Record Length,...' in column A", Format::tds);
  expect_error("ks5.csv", "t,a\n0,1\n1,2\n", 3, "no 'Second,...' header row", Format::siglent);
  expect_error("pl.csv", "t,a\n0,1\n", 1, "(Keysight InfiniiVision header)", Format::keysight);
}

TEST(ScopeErrors, VendorMetadata) {
  expect_error("rigol-inc.csv", "X,CH1,Start,Increment,\nSequence,Volt,0,0\n0,1,\n1,2,\n", 2,
               "Increment is not a positive number");
  expect_error("rigol-start.csv", "X,CH1,Start,Increment,\nSequence,Volt,abc,1e-6\n0,1,\n1,2,\n", 2,
               "Start is not a number");
  expect_error("lecroy-seq.csv",
               "LECROYWR104Xi,1,Waveform\nSegments,2,SegmentSize,2\nSegment,TrigTime,TimeSinceSegment1\n"
               "#1,x,0\n#2,x,1\nTime,Ampl\n0,1\n1,2\n",
               2, "Segments is 2, expected 1");
  expect_error("rigol-huge.csv", "X,CH1,Start,Increment,\nSequence,Volt,0,1e300\n0,1,\n1e10,2,\n", 4,
               "column 1 is out of range once converted to SI");
  expect_error("kv.csv", "t,CH1 [kV]\n0,1\n1,1e308\n", 3, "column 2 is out of range once converted to SI");
  expect_error("span.csv", "t,a\n-1e308,1\n1e308,1\n", 2, "time column spans more than the double range");
  expect_error("dupch.csv", "t,CH1,CH1 [V]\n0,1,2\n1,2,3\n", 1, "both name CH1");
  expect_error("plain-ms.csv", "t [V],a\n0,1\n1,2\n", 1, "expected a time unit");
}

TEST(ScopeErrors, FilesThatAreNotReadable) {
  const std::string dir = (fs::path(testing::TempDir()) / "scope_test_dir.csv").string();
  fs::create_directories(dir);
  try {
    read_file(dir);
    FAIL();
  } catch (const ReadError& e) {
    EXPECT_EQ(std::string(e.what()), dir + ": not a regular file, expected a scope export");
  }
  EXPECT_THROW(read_file(dir + "/missing.csv"), ReadError);
  ReadOptions small;
  small.max_bytes = 10;
  try {
    read_file(kFix + "plain.csv", small);
    FAIL();
  } catch (const ReadError& e) {
    EXPECT_NE(std::string(e.what()).find("expected at most 10 bytes"), std::string::npos) << e.what();
  }
}

TEST(ScopeErrors, ChannelThatIsNotThere) {
  const auto c = read_file(kFix + "keysight.csv");
  try {
    c.channel("CH7");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              kFix + "keysight.csv: no channel 'CH7'; available: 1 = CH1, 2 = CH2, 3 = CH3, 4 = CH4");
  }
  EXPECT_EQ(c.find("MATH"), nullptr);
}

TEST(ScopeErrors, SingleChannelFilesThatDoNotFitTogether) {
  const std::string a = temp_file("a_ch2.csv", "t,v\n0,1\n1e-6,2\n2e-6,3\n");
  const std::string b = temp_file("b_ch4.csv", "t,v\n0,1\n1e-6,2\n3e-6,3\n");
  const std::string c = temp_file("c_ch4.csv", "t,v\n0,1\n1e-6,2\n");
  const std::string d = temp_file("d_ch2.csv", "t,v\n0,5\n1e-6,6\n2e-6,7\n");
  const std::string e = temp_file("nameless.csv", "t,v\n0,5\n1e-6,6\n2e-6,7\n");
  auto message = [](const std::vector<std::string>& files) {
    try {
      read_captures(files);
    } catch (const ReadError& err) {
      return std::string(err.what());
    }
    return std::string("no error");
  };
  const std::string m1 = message({a, b});
  EXPECT_NE(m1.find(b + ": time base differs from " + a + ": sample 3 is at 2e-06 s there, 3e-06 s here"),
            std::string::npos)
      << m1;
  const std::string m2 = message({a, c});
  EXPECT_NE(m2.find("time base differs from " + a + ": 3 samples there, 2 here"), std::string::npos) << m2;
  const std::string m3 = message({a, d});
  EXPECT_NE(m3.find(d + ": holds CH2 like " + a), std::string::npos) << m3;
  const std::string m4 = message({a, e});
  EXPECT_NE(m4.find(e + ": cannot tell which channel the file holds"), std::string::npos) << m4;
  // Alone, a single-channel file needs no channel in its name: its channel is CH1.
  EXPECT_EQ(read_captures({e})[0].channels[0].alias, "CH1");
  const auto ok = read_captures({d, temp_file("e_ch4.csv", "t,v\n0,1\n1e-6,2\n2e-6,3\n")});
  ASSERT_EQ(ok.size(), 1u);
  EXPECT_DOUBLE_EQ(ok[0].channel("CH2").values[2], 7.0);
  EXPECT_DOUBLE_EQ(ok[0].channel("CH4").values[2], 3.0);
}

// Issue 21: the channel token anywhere in a per-channel file name, as a whole token in any case.
TEST(ScopeNames, ChannelTokenAnywhereInTheFileName) {
  EXPECT_EQ(channel_number_in_file_name("run3_C2--Trace--00000.csv"), 2);
  EXPECT_EQ(channel_number_in_file_name("bench-2026-05-04.CH3.CSV"), 3);
  EXPECT_EQ(channel_number_in_file_name("data/Ch2_final.csv"), 2);
  EXPECT_EQ(channel_number_in_file_name("shot 7 CHAN4 (renamed).csv"), 4);
  EXPECT_EQ(channel_number_in_file_name("x_f0000ch1_copy.CSV"), 1);
  EXPECT_EQ(channel_number_in_file_name("capture_2.csv"), 2);          // "_2." alone names CH2
  EXPECT_EQ(channel_number_in_file_name("capture_9.csv"), 0);          // no scope has a CH9 bare number
  EXPECT_EQ(channel_number_in_file_name("ch3_capture_2.csv"), 3);      // "_2" does not count beside a token
  EXPECT_EQ(channel_number_in_file_name("scope_ch2x.csv"), 0);         // not a whole token
  EXPECT_EQ(channel_number_in_file_name("2026-05-04.csv"), 0);
  const auto amb = channel_in_file_name("CH2_vs_ch3.csv");
  EXPECT_TRUE(amb.ambiguous);
  EXPECT_EQ(amb.number, 0);
  EXPECT_EQ(amb.tokens, "'CH2', 'ch3'");
  EXPECT_FALSE(channel_in_file_name("CH2_ch2.csv").ambiguous);  // the same channel twice is one channel
}

namespace {

// A small three-channel run as the export writes it (CH2 drive, CH3 sensor, CH4 current).
Recording small_recording() {
  std::vector<double> t;
  std::vector<AnalogChannel> ch = {{2, "V", {}}, {3, "V", {}}, {4, "A", {}}};
  for (int k = 0; k < 400; ++k) {
    const double tt = -40e-6 + k * 0.4e-6;
    t.push_back(tt);
    ch[0].values.push_back(tt < 0 ? 150.0 : std::max(0.0, 150.0 * (1 - tt / 60e-6)));
    ch[1].values.push_back(0.35 - 0.3 * std::min(1.0, std::max(0.0, tt / 100e-6)));
    ch[2].values.push_back(tt < 0 ? 0.0 : -12.0 * std::exp(-tt / 40e-6));
  }
  RecordSettings s;
  s.noise_lsb = 0.7;
  s.seed = 3;
  return record(t, ch, s);
}

}  // namespace

// Issue 21: the scope export, written in each of the eight layouts, reads back through the
// readers (detected, every channel mapped, values and times as recorded).
TEST(ScopeExport, EveryLayoutReadsBackThroughTheReaders) {
  const Recording rec = small_recording();
  // 8-bit at the stated scale: the drive spans 150 V -> 20 V/div, LSB 20 * 10 / 256 V.
  EXPECT_DOUBLE_EQ(rec.channels[0].per_division, 20.0);
  EXPECT_DOUBLE_EQ(rec.channels[0].lsb, 20.0 * 10 / 256);
  EXPECT_EQ(rec.channels[0].clipped, 0u);
  for (Format f : {Format::plain, Format::semicolon, Format::tek, Format::tds, Format::keysight, Format::rigol, Format::lecroy,
                   Format::siglent}) {
    const auto files = render(rec, f, "run");
    std::vector<std::string> paths;
    const fs::path dir = fs::path(testing::TempDir()) / "scope_export" / std::string(format_name(f));
    fs::create_directories(dir);
    for (const auto& file : files) {
      paths.push_back((dir / file.name).string());
      std::ofstream(paths.back(), std::ios::binary) << file.content;
    }
    const bool per_channel = f == Format::tds || f == Format::lecroy || f == Format::siglent;
    EXPECT_EQ(files.size(), per_channel ? 3u : 1u) << format_name(f);
    const auto caps = read_captures(paths);
    ASSERT_EQ(caps.size(), 1u) << format_name(f);
    const Capture& c = caps[0];
    EXPECT_EQ(c.format, f) << format_name(f);
    ASSERT_EQ(c.time.size(), rec.time.size()) << format_name(f);
    for (std::size_t k = 0; k < c.time.size(); ++k) ASSERT_NEAR(c.time[k], rec.time[k], 1e-12) << format_name(f) << " " << k;
    EXPECT_NEAR(c.sample_interval, 0.4e-6, 1e-12) << format_name(f);
    for (const auto& rc : rec.channels) {
      const Channel& ch = c.channel("CH" + std::to_string(rc.number));
      if (f != Format::lecroy) {  // LeCroy's Ampl column has no unit
        EXPECT_EQ(ch.unit, rc.unit) << format_name(f) << " CH" << rc.number;
      }
      double worst = 0;
      for (std::size_t k = 0; k < ch.values.size(); ++k) worst = std::max(worst, std::fabs(ch.values[k] - rc.values[k]));
      EXPECT_LT(worst, 1e-3 * rc.lsb) << format_name(f) << " CH" << rc.number;  // the printed codes, not rounded away
    }
  }
}

TEST(ScopeExport, QuantisationNoiseAndSeed) {
  const Recording a = small_recording(), b = small_recording();
  EXPECT_EQ(a.channels[1].values, b.channels[1].values);  // same seed, same bytes
  // Every value is offset + code * LSB with the code on the 8-bit screen.
  for (const auto& c : a.channels)
    for (double v : c.values) {
      const double code = (v - c.offset) / c.lsb;
      EXPECT_NEAR(code, std::round(code), 1e-9);
      EXPECT_GE(code, -128);
      EXPECT_LE(code, 127);
    }
  // The noise before the edge: 0.7 LSB rms before rounding gives a spread near sqrt(0.49 + 1/12) LSB.
  const auto& cur = a.channels[2];
  double s = 0, ss = 0;
  int n = 0;
  for (std::size_t k = 0; k < a.time.size(); ++k)
    if (a.time[k] < 0) s += cur.values[k], ss += cur.values[k] * cur.values[k], ++n;
  const double sd = std::sqrt(ss / n - (s / n) * (s / n)) / cur.lsb;
  EXPECT_NEAR(sd, std::sqrt(0.49 + 1.0 / 12), 0.15);
  EXPECT_THROW(record({0, 1e-6, 3e-6}, {{1, "V", {0, 0, 0}}}, {}), std::invalid_argument);  // not uniform
}

// Issue 21: per-channel files renamed by a user (prefix, suffix, mixed case) of each
// per-channel layout are grouped and mapped; ambiguous names are refused in one line; the
// file's metadata wins over its name.
TEST(ScopeNames, RenamedPerChannelFilesAreGroupedAndMapped) {
  const Recording rec = small_recording();
  const std::vector<std::vector<std::string>> renames = {
      {"run3_F0000CH2.CSV", "run3_f0000ch3.csv", "run3_F0000Ch4_copy.CSV"},        // tds
      {"run3_C2--Trace--00000.csv", "run3_c3--trace--00000.CSV", "C4Trace00000_b.csv"},  // lecroy
      {"bench-2026-05-04.CH2.CSV", "bench-2026-05-04.ch3.csv", "bench-2026-05-04.Chan4.csv"},  // siglent
  };
  const Format fs3[] = {Format::tds, Format::lecroy, Format::siglent};
  for (std::size_t i = 0; i < 3; ++i) {
    const auto files = render(rec, fs3[i], "run");
    std::vector<std::string> paths;
    for (std::size_t j = 0; j < files.size(); ++j) paths.push_back(temp_file(renames[i][j], files[j].content));
    std::reverse(paths.begin(), paths.end());  // the order given does not matter
    const auto caps = read_captures(paths);
    ASSERT_EQ(caps.size(), 1u) << format_name(fs3[i]);
    ASSERT_EQ(caps[0].channels.size(), 3u);
    EXPECT_EQ(caps[0].channels[0].alias, "CH2");
    EXPECT_EQ(caps[0].channels[1].alias, "CH3");
    EXPECT_EQ(caps[0].channels[2].alias, "CH4");
    EXPECT_NEAR(caps[0].channel("CH2").values[0], rec.channels[0].values[0], 1e-3 * rec.channels[0].lsb) << format_name(fs3[i]);
  }
  // Ambiguous: the LeCroy file (no channel in its content) named after two channels.
  const auto lc = render(rec, Format::lecroy, "run");
  const std::string a = temp_file("C2_or_C3--Trace.csv", lc[0].content), b = temp_file("C4--Trace--00000.csv", lc[2].content);
  const std::string m = error_of([&] { read_captures({a, b}); });
  EXPECT_NE(m.find(a + ": cannot tell which channel the file holds: its name has the channel tokens 'C2', 'C3'"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos);
  // Two files claiming one channel.
  const std::string c = temp_file("x_C2--Trace.csv", lc[0].content), d = temp_file("y_ch2.csv", lc[1].content);
  const std::string m2 = error_of([&] { read_captures({c, d}); });
  EXPECT_NE(m2.find(d + ": holds CH2 like " + c), std::string::npos) << m2;
  // Metadata wins: a Siglent file says CH3 inside, whatever its name says.
  const auto sg = render(rec, Format::siglent, "run");
  const std::string e = temp_file("renamed_CH2.csv", sg[1].content), g = temp_file("other_CH4.csv", sg[2].content);
  const auto caps = read_captures({e, g});
  ASSERT_EQ(caps.size(), 1u);
  EXPECT_EQ(caps[0].channels[0].alias, "CH3");
  EXPECT_EQ(caps[0].channels[0].file, e);
}

TEST(ScopeTimeBase, GapsJitterAndStretches) {
  std::vector<double> t;
  for (int k = 0; k < 1000; ++k) t.push_back(k * 0.4e-6 + (k >= 600 ? 50 * 0.4e-6 : 0.0));
  t.push_back(1000.0);  // an outlier stamp at the end
  const TimeBase tb = analyse_time_base(t);
  EXPECT_NEAR(tb.interval, 0.4e-6, 1e-15);
  EXPECT_LT(tb.jitter, 1e-6);
  ASSERT_EQ(tb.gaps.size(), 2u);
  EXPECT_EQ(tb.gaps[0].index, 600u);
  EXPECT_NEAR(tb.gaps[0].missing, 50.0, 1e-6);
  EXPECT_EQ(tb.gaps[1].index, 1000u);
  ASSERT_EQ(tb.stretches.size(), 3u);
  EXPECT_EQ(tb.stretches[1].begin, 600u);
  EXPECT_EQ(tb.stretches[1].end, 1000u);
  std::vector<double> rep = {0, 1, 1, 2};
  EXPECT_EQ(analyse_time_base(rep).non_increasing, 2u);
}
}  // namespace scope_cases
