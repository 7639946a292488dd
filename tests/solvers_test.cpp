// The one-place helpers below the engines: the CVODE wrapper, the NLopt driver, the status
// vocabulary, the text module, the bounded file read and the random-number module.
#include <gtest/gtest.h>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "fit/least_squares.hpp"
#include "rng/random.hpp"
#include "solvers/cvode.hpp"
#include "solvers/nlopt_driver.hpp"
#include "solvers/termination.hpp"
#include "text/csv_reader.hpp"
#include "text/file.hpp"
#include "text/text.hpp"

namespace solvers_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {

// y' = -2 y: the exact solution e^{-2 t} checks the wrapper's set-up end to end.
int decay(sunrealtype, N_Vector y, N_Vector dy, void*) {
  NV_Ith_S(dy, 0) = -2.0 * NV_Ith_S(y, 0);
  return 0;
}
int decay_jac(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void*, N_Vector, N_Vector, N_Vector) {
  SM_ELEMENT_D(J, 0, 0) = -2.0;
  return 0;
}

solvers::CvodeSetup decay_setup() {
  solvers::CvodeSetup s;
  s.n = 1;
  s.rhs = decay;
  s.jac = decay_jac;
  s.rtol = 1e-10;
  s.atol = {1e-14};
  return s;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Cvode, IntegratesTheDecayToItsExactValue) {
  solvers::CvodeSolver cv(decay_setup());
  NV_Ith_S(cv.y(), 0) = 1.0;
  solvers::cvode_check(CVodeReInit(cv.mem(), 0.0, cv.y()), "CVodeReInit");
  double t = 0.0;
  solvers::cvode_check(CVode(cv.mem(), 1.0, cv.y(), &t, CV_NORMAL), "CVode");
  // rtol 1e-10: the global error of BDF stays within ~1e-8 of e^-2 over one time constant pair.
  EXPECT_NEAR(NV_Ith_S(cv.y(), 0), std::exp(-2.0), 1e-8);
  EXPECT_DOUBLE_EQ(t, 1.0);
  const solvers::CvodeCounters c = cv.counters();
  EXPECT_GT(c.steps, 10);
  EXPECT_GE(c.rhs_evals, c.steps);
}

TEST(Cvode, AFailedSetUpThrowsNamingTheCallAndTheFlag) {
  solvers::CvodeSetup s = decay_setup();
  s.rtol = -1.0;  // CVodeSVtolerances refuses a negative relative tolerance
  EXPECT_EQ(error_of([&] { solvers::CvodeSolver cv(s); }), "CVodeSVtolerances failed: CV_ILL_INPUT");
  s = decay_setup();
  s.atol = {};
  EXPECT_NE(error_of([&] { solvers::CvodeSolver cv(s); }).find("n states need n absolute tolerances"), std::string::npos);
  EXPECT_EQ(solvers::cvode_flag_name(CV_TOO_MUCH_WORK), "CV_TOO_MUCH_WORK");
}

TEST(NloptDriver, FindsTheMinimumAndKeepsTheBestPoint) {
  solvers::MinimizeOptions o;
  o.algorithm = nlopt::LN_BOBYQA;
  o.lower = {-1.0, -1.0};
  o.upper = {1.0, 1.0};
  o.xtol_abs = 1e-10;
  o.max_evaluations = 500;
  const auto r = solvers::minimize(
      [](const double* x) { return (x[0] - 0.3) * (x[0] - 0.3) + (x[1] + 0.2) * (x[1] + 0.2); }, {0.0, 0.0}, o);
  ASSERT_TRUE(r.ended_normally());
  EXPECT_NEAR(r.best[0], 0.3, 1e-6);
  EXPECT_NEAR(r.best[1], -0.2, 1e-6);
  EXPECT_LE(r.best_f, r.f);  // the best point seen is never worse than NLopt's
  EXPECT_GT(r.evaluations, 5);
}

TEST(NloptDriver, CarriesTheObjectivesExceptionThrough) {
  solvers::MinimizeOptions o;
  o.lower = {-1.0};
  o.upper = {1.0};
  o.max_evaluations = 100;
  int n = 0;
  EXPECT_EQ(error_of([&] {
              solvers::minimize(
                  [&](const double* x) {
                    if (++n == 5) throw std::runtime_error("model failed at the fifth point");
                    return x[0] * x[0];
                  },
                  {0.5}, o);
            }),
            "model failed at the fifth point");
  EXPECT_EQ(n, 5);  // NLopt stopped at once
}

TEST(NloptDriver, SeedsNloptsOwnGenerator) {
  auto run = [](std::uint64_t seed) {
    solvers::MinimizeOptions o;
    o.algorithm = nlopt::GN_ISRES;
    o.lower = {-2.0, -2.0};
    o.upper = {2.0, 2.0};
    o.max_evaluations = 300;
    o.seed = seed;
    return solvers::minimize(
        [](const double* x) { return 100 * std::pow(x[1] - x[0] * x[0], 2) + std::pow(1 - x[0], 2); }, {0.0, 0.0}, o);
  };
  const auto a = run(7), b = run(7), c = run(8);
  EXPECT_EQ(a.best, b.best);  // the same seed: the same candidates, bit for bit
  EXPECT_NE(a.best, c.best);  // another seed: other candidates
}

TEST(Termination, OneVocabulary) {
  using solvers::Termination;
  EXPECT_TRUE(solvers::usable(Termination::converged));
  EXPECT_TRUE(solvers::usable(Termination::no_convergence));
  EXPECT_TRUE(solvers::usable(Termination::stopped));
  EXPECT_FALSE(solvers::usable(Termination::failure));
  EXPECT_STREQ(solvers::termination_name(Termination::no_convergence), "no_convergence");
}

TEST(Text, TrimAndSplit) {
  EXPECT_EQ(text::trim("  m = 1 \t"), "m = 1");
  EXPECT_EQ(text::trim(" \t "), "");
  EXPECT_EQ(text::trim("\" 5 \"", " \t\""), "5");
  EXPECT_EQ(text::trim("\n x\r\n", text::kWhiteSpace), "x");
  const auto f = text::split(" a : b::c ", ':', text::kBlanks);
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0], "a");
  EXPECT_EQ(f[1], "b");
  EXPECT_EQ(f[2], "");
  EXPECT_EQ(f[3], "c");
  EXPECT_EQ(text::split_copy("x,,y", ','), (std::vector<std::string>{"x", "", "y"}));
  EXPECT_EQ(text::split("", ',').size(), 1u);
  EXPECT_TRUE(text::istarts("LeCroy WaveRunner", "LECROY"));
  EXPECT_FALSE(text::iequal("time", "times"));
}

TEST(Text, BoundedRead) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("piezo_text_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string file = (dir / "a.csv").string();
  std::ofstream(file) << "t,v\n0,1\n";
  const text::FileText ok = text::read_bounded(file, 100);
  EXPECT_EQ(ok.failure, text::ReadFailure::none);
  EXPECT_EQ(ok.data, "t,v\n0,1\n");
  const text::FileText big = text::read_bounded(file, 4);
  EXPECT_EQ(big.failure, text::ReadFailure::too_large);
  EXPECT_EQ(big.size, 8u);
  EXPECT_EQ(text::read_bounded(dir.string(), 100).failure, text::ReadFailure::folder);
  EXPECT_EQ(text::read_bounded("/dev/zero", 100).failure, text::ReadFailure::not_regular);
  EXPECT_EQ(text::read_bounded((dir / "none").string(), 100).failure, text::ReadFailure::cannot_open);
  fs::remove_all(dir);
}

TEST(Text, CsvReaderRowsCellsAndPolicies) {
  // BOM skipped, CRLF stripped, '#' comments and blank lines skipped (rows still counted).
  text::CsvOptions o;
  o.delimiters = ",;";
  o.comment = '#';
  o.skip_blank = true;
  const std::string t = "\xEF\xBB\xBFt;v\r\n# note\n\n 0 , 1 ,\n2,3";
  text::CsvReader r(t, o);
  text::CsvLine l;
  ASSERT_TRUE(r.next(l));
  EXPECT_EQ(l.text, "t;v");
  EXPECT_EQ(l.row, 1u);
  ASSERT_TRUE(r.next(l));
  EXPECT_EQ(l.row, 4u);  // rows 2 (comment) and 3 (blank) skipped
  const auto c = r.cells(l.text);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].text, "0");
  EXPECT_EQ(c[1].text, "1");
  EXPECT_EQ(c[1].column, 2u);
  EXPECT_EQ(text::split_fields(l.text, o).size(), 2u);  // the trailing empty cell dropped
  ASSERT_TRUE(r.next(l));
  EXPECT_EQ(l.row, 5u);
  EXPECT_FALSE(l.terminated);  // no newline after the last line
  EXPECT_FALSE(r.next(l));
  // Column and row limits, and the CR refusal, with their positions.
  o.max_columns = 2;
  o.max_rows = 1;
  text::CsvReader lim("a,b,c\nd\n", o);
  ASSERT_TRUE(lim.next(l));
  try {
    (void)lim.cells(l.text);
    ADD_FAILURE() << "three cells past max_columns 2";
  } catch (const text::CsvError& e) {
    EXPECT_EQ(e.problem, text::CsvProblem::too_many_columns);
    EXPECT_EQ(e.row, 1u);
    EXPECT_EQ(e.column, 3u);
    EXPECT_STREQ(e.what(), "row 1: 3 columns, expected at most 2");
  }
  EXPECT_THROW(lim.next(l), text::CsvError);  // row 2 past max_rows 1
  text::CsvOptions strict;
  strict.cr = text::CrPolicy::refuse;
  std::istringstream in("h\nx,1\r\n");  // streamed, as a merge reads a shard
  text::CsvReader s(in, strict);
  ASSERT_TRUE(s.next(l));
  EXPECT_TRUE(l.terminated);
  try {
    s.next(l);
    ADD_FAILURE() << "CRLF accepted";
  } catch (const text::CsvError& e) {
    EXPECT_EQ(e.problem, text::CsvProblem::crlf);
    EXPECT_EQ(e.row, 2u);
  }
  o = {};
  o.max_bytes = 3;
  EXPECT_THROW(text::CsvReader("a,b\n", o), text::CsvError);
}

TEST(Rng, BoxMullerFromAGeneratorPassedIn) {
  // The first draw from std::mt19937_64 with its default seed 5489 is fixed by the standard
  // (14514284786278117030); Box-Muller of the first two draws, computed here independently.
  std::mt19937_64 g1(5489), g2(5489);
  const double u1 = (static_cast<double>(g2() >> 11) + 0.5) * 0x1p-53;
  const double u2 = static_cast<double>(g2() >> 11) * 0x1p-53;
  EXPECT_EQ(rng::box_muller(g1), std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2));
  // SplitMix64 from seed 0 (reference splitmix64.c).
  rng::SplitMix64 sm(0);
  EXPECT_EQ(sm.next(), 0xe220a8397b1dcdafULL);
}

TEST(Termination, FitSummaryReportsConvergedAndFailure) {
  // y = a (1 - e^{-t / tau}) sampled exactly at 40 points: the fit must reach a = 2, tau = 0.3.
  fit::Problem p;
  p.parameters = {{"a", 1.0, 0.1, 10.0}, {"tau", 1.0, 0.01, 10.0}};
  p.num_residuals = 40;
  p.residuals = [](const double* th, double* r) {
    for (int k = 0; k < 40; ++k) {
      const double t = 0.05 * k;
      r[k] = th[0] * (1 - std::exp(-t / th[1])) - 2.0 * (1 - std::exp(-t / 0.3));
    }
    return true;
  };
  const fit::Summary ok = fit::solve(p);
  EXPECT_EQ(ok.termination, solvers::Termination::converged) << ok.message;
  EXPECT_TRUE(ok.usable());
  EXPECT_NEAR(ok.theta[0], 2.0, 1e-6);
  EXPECT_NEAR(ok.theta[1], 0.3, 1e-6);
  p.residuals = [](const double*, double*) { return false; };  // the model never evaluates
  const fit::Summary bad = fit::solve(p);
  EXPECT_EQ(bad.termination, solvers::Termination::failure);
  EXPECT_FALSE(bad.usable());
  EXPECT_EQ(bad.message, "the model could not be evaluated at any point tried");
}
}  // namespace solvers_cases
