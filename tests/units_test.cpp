#include <gtest/gtest.h>

#include "units/quantity.hpp"

namespace units_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::units::kind;
using piezo::units::parse_as;

TEST(Units, ParsesTheBriefsExamples) {
  EXPECT_DOUBLE_EQ(parse_as("250us", kind("time")), 250e-6);
  EXPECT_DOUBLE_EQ(parse_as("415g", kind("mass")), 0.415);
  EXPECT_DOUBLE_EQ(parse_as("9.6uF", kind("capacitance")), 9.6e-6);
  EXPECT_DOUBLE_EQ(parse_as("90N/um", kind("stiffness")), 90e6);
  EXPECT_DOUBLE_EQ(parse_as("10%", kind("dimensionless")), 0.10);
  EXPECT_DOUBLE_EQ(parse_as("150 us", kind("time")), 150e-6);
}

TEST(Units, CompoundAndPrefixedUnits) {
  EXPECT_DOUBLE_EQ(parse_as("550Ns/m", kind("damping")), 550.0);
  EXPECT_DOUBLE_EQ(parse_as("550 N*s/m", kind("damping")), 550.0);
  EXPECT_DOUBLE_EQ(parse_as("-8mV/um", kind("voltage_per_length")), -8000.0);
  EXPECT_DOUBLE_EQ(parse_as("27N/V", kind("force_per_voltage")), 27.0);
  EXPECT_DOUBLE_EQ(parse_as("50kHz", kind("frequency")), 50e3);
  EXPECT_DOUBLE_EQ(parse_as("0.95uH", kind("inductance")), 0.95e-6);
  EXPECT_DOUBLE_EQ(parse_as("5.3mOhm", kind("resistance")), 5.3e-3);
  EXPECT_DOUBLE_EQ(parse_as("0.8kg", kind("mass")), 0.8);
  EXPECT_DOUBLE_EQ(parse_as("44um", kind("length")), 44e-6);
  EXPECT_DOUBLE_EQ(parse_as("1.5e-3", kind("time")), 1.5e-3);  // bare number is SI
}

TEST(Units, RejectsWrongDimensionWithTheExpectedKind) {
  try {
    parse_as("90N/V", kind("stiffness"));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stiffness"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("N/m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_as("150 parsecs", kind("time")), std::invalid_argument);
  EXPECT_THROW(parse_as("us", kind("time")), std::invalid_argument);
  EXPECT_THROW(parse_as("NaN s", kind("time")), std::invalid_argument);
  EXPECT_THROW(parse_as("10%", kind("time")), std::invalid_argument);
}

TEST(Units, FormatsWithEngineeringPrefixes) {
  EXPECT_EQ(piezo::units::format(2.73e-4, "s"), "273 us");
  EXPECT_EQ(piezo::units::format(9.6e-6, "F"), "9.6 uF");
  EXPECT_EQ(piezo::units::format(-21.3, "A"), "-21.3 A");
  EXPECT_EQ(piezo::units::format(0.0, "m"), "0 m");
}
}  // namespace units_cases
