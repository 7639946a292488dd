#pragma once
/// @file margins.hpp
/// Every gain, phase and delay margin of a loop L (like MATLAB allmargin or python-control
/// stability_margins(returnall=True)), found so that no crossing can be missed: the crossings are
/// the roots on the unit circle (discrete) or the imaginary axis (continuous) of
///   |N|^2 - l^2 |D|^2          (magnitude crossing |L| = l),
///   Im(N conj D)               (phase crossing, L real),
/// written as polynomials (z^n N(z) N(1/z) ..., or N(sigma) N(-sigma) ...). Each root is then
/// refined by Newton's method on the frequency and checked on L itself. Discrete polynomials are
/// solved in the w-plane (z = (1+w)/(1-w)), where fast sampling does not crowd the roots at z = 1.
/// Crossings below 1e-7 of Nyquist (or of w0) and gain margins beyond +-150 dB are not reported.
/// The *_grid variants take the roots of the same polynomials from their sign changes on a
/// FeatureGrid built from the poles and zeros instead of from companion eigenvalues.

#include <array>
#include <cmath>
#include <span>
#include <vector>

#include "lti/polynomial.hpp"
#include "lti/system.hpp"

namespace piezo::lti {

/// One margin and the frequency where it is measured.
struct MarginPoint {
  double value = NAN;   ///< dB (gain), degrees (phase) or seconds (delay)
  double freq_hz = NAN;
};

struct Margins {
  std::vector<MarginPoint> gain;   ///< GM = -20 log10 |L| at each crossing of -180 deg
  std::vector<MarginPoint> phase;  ///< PM = 180 + angle(L), in (-180, 180], at each |L| = 1
  std::vector<MarginPoint> delay;  ///< DM = PM/w at each |L| = 1 (negative when PM is)
  MarginPoint gm;  ///< the gain margin nearest 0 dB (value +inf when L never crosses -180 deg)
  MarginPoint pm;  ///< the phase margin nearest 0 deg (value +inf when |L| never crosses 1)
  MarginPoint dm;  ///< the smallest delay margin
};

/// All margins of L. Frequencies strictly between 0 and Nyquist, plus DC / Nyquist when L is
/// real and negative there.
Margins all_margins(const Rational& L);

/// The nearest margins only (Margins::gm, pm, dm without the lists).
struct NearestMargins {
  MarginPoint gm, pm, dm;
};
/// Same crossings as all_margins, without allocation up to loop degree kStackDegree / 2.
NearestMargins nearest_margins(const RationalView& L);

/// Sorted frequencies [rad/s] in (0, nyquist] where |H(jw)| = level.
std::vector<double> magnitude_crossings(const Rational& H, double level);

/// Largest |H| over the frequency curve (the H-infinity norm for a stable H) and where it is:
/// the extrema of |H|^2 = P(u)/Q(u), u = nu^2, are the positive real roots of P'Q - PQ'; DC and
/// Nyquist (or infinity) are checked too. Infinite when H has a pole on the curve. No
/// allocation up to degree kStackDegree / 2.
struct Peak {
  double value = NAN;    ///< |H| (linear)
  double freq_hz = NAN;
};
Peak peak_gain(const RationalView& H);

/// N and D of H as polynomials of the curve's variable, padded to one size (that of H's longer
/// polynomial): sigma for a continuous H, the w-plane for a discrete one ((1-w)^n p((1+w)/(1-w)),
/// n + 1 the size). What the crossing and peak polynomials are built from. The *_grid functions
/// build H's own unless given them: T = N/(N+D) and S = D/(N+D) of a loop L = N/D with these
/// sizes share L's (the map is linear).
struct CurvePolys {
  explicit CurvePolys(const RationalView& H);
  /// Given ones (the same size; std::invalid_argument otherwise).
  CurvePolys(PolyView n, PolyView d);
  SmallBuf<double> N, D;
};

/// Points a decade of FeatureGrid's logarithmic grid.
constexpr int kPeakGridPerDecade = 12;
/// Lightly damped features FeatureGrid refines around (further ones are ignored).
constexpr std::size_t kPeakMaxFeatures = 64;

/// A grid of nu (the w-plane frequency of a discrete H, z = (1+j nu)/(1-j nu); sigma = j nu for a
/// continuous one) fine enough to resolve every extremum and every crossing of a level of |H|
/// and of arg H, for the H whose poles and zeros are among `features` (in that plane: w =
/// (z-1)/(z+1) for a discrete H, sigma = s/w0 for a continuous one; non-finite ones are ignored,
/// |r| <= 1e-12 counts as 0). Logarithmic from 1e-4 of the smallest to 1e4 times the largest
/// non-zero |r| (clamped to 1e-8..1e8), kPeakGridPerDecade points a decade within a decade of
/// them and 3 a decade beyond (where every term below is within 1 % of its asymptote), plus,
/// around every feature r with |Re r| < 0.5 |r|, a sub-grid of 17 points spaced |Re r| / 2 within
/// 4 |Re r| of nu = |Im r| (once for a conjugate pair). Why this grid suffices: log|H(j nu)| =
/// c + sum over zeros - sum over poles of log|j nu - r|, and arg H likewise with arg(j nu - r);
/// each term varies on the scale |Re r| near nu = |Im r| and on a logarithmic scale elsewhere.
/// Outside the grid's span |H|^2 differs from its limit by a relative O((span margin)^-2) = 1e-8.
/// Built once, it serves every function of the same loop (a superset of H's features only
/// refines it).
class FeatureGrid {
 public:
  explicit FeatureGrid(std::span<const Complex> features);
  /// u = nu^2 at every point, sub-grid after sub-grid, each ascending.
  std::span<const double> u() const { return {u_.data(), n_}; }
  /// One past the last point of sub-grid i (n of them; u().size() beyond).
  std::size_t segment_end(std::size_t i) const { return i < n_seg_ ? seg_end_[i] : n_; }
  double lo() const { return lo_; }  ///< smallest nu of the logarithmic grid
  double hi() const { return hi_; }  ///< largest nu of the logarithmic grid

 private:
  std::array<double, 17 * kPeakMaxFeatures + 16 * kPeakGridPerDecade + 16> u_;
  std::array<std::size_t, kPeakMaxFeatures + 1> seg_end_;
  std::size_t n_ = 0, n_seg_ = 0;
  double lo_ = 1e-8, hi_ = 1e8;
};

/// The same peak without the roots of P'Q - PQ' (degree 2n - 4 in u): P'Q - PQ' is sampled on
/// `grid`, each change of sign from + to - (a maximum of |H|) is refined by regula falsi in u,
/// and |H| is evaluated there, at DC and at Nyquist (or infinity) as peak_gain does. No
/// allocation up to degree kStackDegree / 2.
Peak peak_gain_grid(const RationalView& H, const FeatureGrid& grid, const CurvePolys* polys = nullptr);
/// The same on the grid of H's poles and zeros `features` (FeatureGrid).
Peak peak_gain_grid(const RationalView& H, std::span<const Complex> features);

/// nearest_margins with the crossing polynomials' positive roots u = nu^2 taken from their sign
/// changes on `grid` (a FeatureGrid of the poles and zeros of L, or of a superset), each bracketed
/// root refined by regula falsi and then by the same Newton steps and checks on L: the same
/// margins. The grid resolves every root for the reason given at FeatureGrid: sign(|L| - 1) and
/// sign(Im L) follow log|L| and arg L. Beyond the grid's span a root is excluded when the
/// constant (leading) coefficient outweighs the bound of the other terms there; when it does not,
/// the companion eigenvalues are used as in nearest_margins. A crossing that only touches the
/// level (a double root) has no sign change and is not reported.
NearestMargins nearest_margins_grid(const RationalView& L, const FeatureGrid& grid,
                                    const CurvePolys* polys = nullptr);

/// First frequency [rad/s] where |H| falls `drop_db` below its DC value (bandwidth at 3 dB);
/// NaN when it never does below Nyquist or H has a pole or zero at DC.
double bandwidth(const RationalView& H, double drop_db = 3.0);
/// The same first crossing from the sign changes of |N|^2 - l^2 |D|^2 on `grid` (a FeatureGrid of
/// the poles and zeros of H, or of a superset), found as nearest_margins_grid finds its crossings;
/// only the lowest accepted candidate is refined on H.
double bandwidth_grid(const RationalView& H, const FeatureGrid& grid, double drop_db = 3.0,
                      const CurvePolys* polys = nullptr);

}  // namespace piezo::lti
