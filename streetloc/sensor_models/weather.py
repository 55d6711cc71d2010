"""Fog and rain on a simulated LiDAR scan (and the visible-band fog transmission for cameras).

Power convention: received power is in units of ``C_A·P_0`` (system constant × pulse peak power).
A Lambertian hard target of reflectivity ρ at range R seen under incidence cosine c returns, in
clear air, ``β_0 / R²`` with ``β_0 = ρ·c/π`` ([F4] with ξ = 1 beyond R_2). A return is detected when
its power is at least ``threshold`` (same units).

Fog follows M. Hahner, C. Sakaridis, D. Dai, L. Van Gool, "Fog Simulation on Real LiDAR Point
Clouds for 3D Object Detection in Adverse Weather", ICCV 2021 (below "Hahner"; section 3, the
LiDAR model of Rasshofer et al., Adv. Radio Sci. 9, 2011). The equations are labelled here rather
than by the paper's numbers:

* [F1] transmitted pulse ``P_T(t) = P_0 sin²(π t / (2 τ_H))`` for ``0 ≤ t ≤ 2 τ_H``, τ_H = 20 ns
  (the value of Hahner's lookup tables);
* [F2] received power ``P_R(R) = C_A P_0 ∫_0^{2τ_H} P_T(t)/P_0 · H(R − c t/2) dt`` with the spatial
  impulse response ``H(R) = ξ(R)/R² · β(R) · T²(R)``, ``T(R) = exp(−α R)``;
* [F3] crossover function ξ: 0 below R_1, 1 above R_2, linear in between (the linear form and the
  values R_1 = 0.9 m, R_2 = 1.0 m of the authors' release);
* [F4] hard target, ``β(R) = β_0 δ(R − R_0)``: peak ``β_0 ξ(R_0)/R_0² · exp(−2 α R_0)``, i.e. the
  clear-air return attenuated by the two-way fog transmission;
* [F5] soft target (the fog in front of the target, constant β): ``P_soft(R) = β ∫ sin²(π (R − x)/(c τ_H))
  · exp(−2 α x) · ξ(x)/x² · Heaviside(R_0 − x) dx`` over the pulse ``R − c τ_H ≤ x ≤ R``;
* [F6] ``α = ln(20)/MOR`` (Koschmieder's 5 % contrast), ``β = 0.046/MOR`` (Hahner's choice);
* [F7] replacement rule: if the maximum of [F5] over the received waveform exceeds [F4], the point
  moves to the (apparent) range of that maximum and takes its power, else it keeps [F4]. Apparent
  range = time-of-flight range − c τ_H/2, Hahner's shift that puts a hard target at R_0.

Calibration of the fog's echo against the target's ([F7] compares the two). With the
substitution ``x = R − c t/2`` the hard-target integral gains the Jacobian ``2/c`` that the
soft-target integral in [F2] keeps as ``dt``; in the same physical units ([F5] over metres, a wall
of its true reflectivity ρ: ``calibration="physical"``) the fog's near-field echo is strong: with
R_2 = 1 m nearly every return is replaced, even at MOR 100 m (for MOR 50 m the echo of a 10 % wall
at 8 m), which no LiDAR in light fog shows. Hahner's release, whose simulation the authors
validated against real foggy scans, compares them otherwise: the fog's response (the integral over
time) times the point's own clear return ``I·R_0²/β_0`` with the hard-target reflectivity
Γ = 10⁻⁶ (β_0 = Γ/π) and β, against ``I·exp(−2αR_0)``. That calibration is the default
(``calibration="release"``): a target's echo loses to the fog's only when the fog has nearly
extinguished it, and a ray with no target returns no fog (the release changes only points it
has).

Rain follows C. Goodin, D. Carruth, M. Doude, C. Hudson, "Predicting the Influence of Rain on LIDAR
in ADAS", Electronics 8(1):89, 2019 (below "Goodin"): their range equation ``P = ρ/z² · exp(−2 α z)``
with [R1] the rain's extinction α, [R2] range noise ``σ = 0.02 z (1 − exp(−R))²``, and a detection
threshold on power. Returns from single drops follow the idea of V. Kilic, D. Hegde, V. Sindagi,
A. B. Cooper, M. A. Foster, V. M. Patel, "Lidar Light Scattering Augmentation (LISA)", 2021: [R3]
drops drawn from the Marshall-Palmer size distribution ``N(D) = 8000 exp(−4.1 R^−0.21 D)`` m⁻³ mm⁻¹
(Marshall & Palmer, J. Meteor. 5, 1948) inside the beam; [R4] a drop whose echo beats the attenuated
target gives a spurious return at its range (the details are in :func:`apply_lidar_rain`). As in
LISA, α comes from the same drop distribution (:func:`rain_extinction`), not from Goodin's fit
``0.01·R^0.6``, which read per metre is ~25× what the drops can extinguish.

Every transcendental function goes through :mod:`streetloc.exact.exactmath` and randomness only through
the passed generator, with a fixed number and order of uniform draws, so that a scan gives the
same bits on every x86-64 CPU.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from streetloc.exact import exactmath

SPEED_OF_LIGHT_M_S = 299_792_458.0
# Hahner's lookup tables use τ_H = 20 ns; R_1, R_2 and the linear ξ are the defaults of their release.
HALF_POWER_PULSE_WIDTH_S = 20e-9
CROSSOVER_START_M = 0.9
CROSSOVER_END_M = 1.0
# Hahner's release: the hard-target reflectivity Γ its fog response is calibrated with.
RELEASE_TARGET_REFLECTIVITY = 1e-6
# Hahner: β = 0.046 / MOR ([F6]).
BACKSCATTER_TIMES_MOR = 0.046
# Marshall & Palmer (1948): N(D) = N_0 exp(−Λ D), N_0 = 8000 m⁻³ mm⁻¹, Λ = 4.1 R^−0.21 mm⁻¹.
MARSHALL_PALMER_N0 = 8000.0
# Drops above ~6 mm break up (Pruppacher & Klett), so the exponential distribution is cut there.
MAX_DROP_DIAMETER_MM = 6.0
# VLP-16 data sheet: beam 9.5 mm × 12.7 mm at the exit, divergence 3.0 mrad × 1.5 mrad; a round
# beam with the geometric means stands in for the ellipse.
BEAM_EXIT_DIAMETER_MM = math.sqrt(9.5 * 12.7)
BEAM_DIVERGENCE_RAD = math.sqrt(3.0e-3 * 1.5e-3)


def _scalar_exp(x: float) -> float:
    # Rate-dependent constants feed every ray, so they too avoid the libm of the running CPU.
    return float(exactmath.exp(np.float64(x)))


def _scalar_log(x: float) -> float:
    return float(exactmath.log(np.float64(x)))


def extinction_from_mor(mor_m: float) -> float:
    """Extinction coefficient α = ln(20)/MOR in 1/m (Koschmieder; [F6])."""
    return math.log(20.0) / float(mor_m)


def backscatter_from_mor(mor_m: float) -> float:
    """Backscattering coefficient β = 0.046/MOR in 1/(m·sr), Hahner's choice ([F6])."""
    return BACKSCATTER_TIMES_MOR / float(mor_m)


def rain_extinction(rate_mmh: float) -> float:
    """Extinction coefficient of rain in 1/m ([R1]): the drops' cross-sections over the
    Marshall-Palmer distribution [R3] (cut at 6 mm) with the extinction efficiency 2 of spheres far
    larger than the wavelength (LISA computes it from the same distribution with Mie theory; at
    905 nm and in the visible it tends to 2): ``α = 2 ∫ π D²/4 · N(D) dD``, in closed form.
    About 1.0e-3 /m at 5 mm/h and 4.3e-3 /m at 50 mm/h (Goodin's fit 0.01·R^0.6 read per metre
    would be ~25× more, more than the drops can extinguish)."""
    rate = float(rate_mmh)
    if rate <= 0.0:
        return 0.0
    slope = marshall_palmer_slope(rate)  # 1/mm
    top = slope * MAX_DROP_DIAMETER_MM
    # ∫_0^Dmax D² e^(−ΛD) dD = (2 − e^(−ΛDmax)(Λ²Dmax² + 2ΛDmax + 2)) / Λ³, D in mm
    moment = (2.0 - _scalar_exp(-top) * (top * top + 2.0 * top + 2.0)) / (slope * slope * slope)
    return 2.0 * (math.pi / 4.0) * 1e-6 * MARSHALL_PALMER_N0 * moment


def crossover(range_m, start_m: float = CROSSOVER_START_M, end_m: float = CROSSOVER_END_M) -> np.ndarray:
    """Crossover function ξ(R): the fraction of the transmitted beam the receiver sees ([F3],
    linear between R_1 and R_2 as in the authors' release)."""
    range_m = np.asarray(range_m, dtype=np.float64)
    return np.clip((range_m - start_m) / (end_m - start_m), 0.0, 1.0)


@dataclass(frozen=True)
class FogProfile:
    """The soft-target (fog) response for one MOR, computed once and looked up per ray.

    ``ranges_m``/``power``: apparent range (time of flight minus half the pulse length, so that a hard
    target at R_0 appears at R_0, as Hahner shifts it) and P_soft of the fog with no target.
    ``target_ranges_m``/``max_power_before``/``max_power_range_m``: for a hard target at R_0, the
    maximum over the received waveform of the fog response truncated at R_0 ([F5] with its
    Heaviside term) and the apparent range of that maximum.
    """

    mor_m: float
    extinction_per_m: float
    backscatter_per_m_sr: float
    step_m: float
    ranges_m: np.ndarray
    power: np.ndarray
    target_ranges_m: np.ndarray
    max_power_before: np.ndarray
    max_power_range_m: np.ndarray


def _pulse_grid(step_m: float, tau_h_s: float) -> tuple[float, int]:
    """Grid step that divides the pulse length c·τ_H into a whole number of cells, so that the sin²
    kernel vanishes at both grid ends and the trapezoidal rule is a plain sum."""
    pulse_length_m = SPEED_OF_LIGHT_M_S * tau_h_s
    cells = max(4, int(round(pulse_length_m / step_m)))
    return pulse_length_m / cells, cells


@functools.lru_cache(maxsize=32)
def fog_profile(mor_m: float, max_range_m: float, step_m: float = 0.05,
                tau_h_s: float = HALF_POWER_PULSE_WIDTH_S, crossover_start_m: float = CROSSOVER_START_M,
                crossover_end_m: float = CROSSOVER_END_M) -> FogProfile:
    """The fog response [F5] for a given MOR, untruncated and truncated at every target
    range on a grid (cached: it depends only on the MOR and the optics constants).

    With ``x = R − c t/2`` the integral is ``P_soft(R; R_0) = β ∫_{R − cτ_H}^{R} sin²(π (R − x)/(c τ_H))
    · exp(−2 α x) · ξ(x)/x² · [x < R_0] dx`` (units of C_A·P_0, see the module docstring), evaluated by
    the trapezoidal rule on a grid of step ≈ ``step_m`` that divides cτ_H. The cumulative sums over
    the kernel give the truncated response for every R_0 at once. ``crossover_start_m`` and
    ``crossover_end_m`` are R_1 and R_2 of ξ (Hahner: R_2 < 10 m for most sensors; a larger R_2
    weakens the near-field fog return).
    """
    alpha = extinction_from_mor(mor_m)
    beta = backscatter_from_mor(mor_m)
    step, pulse_cells = _pulse_grid(step_m, tau_h_s)
    target_cells = int(math.ceil(max_range_m / step)) + 1
    waveform_cells = target_cells + pulse_cells
    x = np.arange(waveform_cells, dtype=np.float64) * step
    # Scatterers nearer than R_1 are outside the receiver's view (ξ = 0), which also keeps 1/x² finite.
    seen = x > crossover_start_m
    x_safe = np.where(seen, x, 1.0)
    overlap = crossover(x, crossover_start_m, crossover_end_m)
    scatter = np.where(seen, exactmath.exp(-2.0 * alpha * x) * overlap / (x_safe * x_safe), 0.0)
    lag = np.arange(pulse_cells + 1)
    sine = exactmath.sin(np.pi * lag / pulse_cells)
    kernel = sine * sine
    kernel[0] = kernel[-1] = 0.0  # sin(π) is 1e-16, not 0: the pulse has ended
    padded = np.concatenate([np.zeros(pulse_cells), scatter])
    # terms[j, l]: the contribution of the scatterer at x_{j−l} to the waveform sample R_j.
    terms = kernel[None, :] * padded[np.arange(waveform_cells)[:, None] - lag[None, :] + pulse_cells]
    # tail[j, l] = Σ_{l' ≥ l} terms[j, l']: only scatterers at x_{j−l'} ≤ x_{j−l}; a sequential cumsum
    # keeps the summation order fixed.
    tail = np.cumsum(terms[:, ::-1], axis=1)[:, ::-1] * (beta * step)
    waveform = tail[:, 0]

    # Truncated at R_0 = x_i: samples j < i see all their scatterers (x_{j−l} < x_i); samples j = i + d
    # (0 ≤ d < pulse length) see lags l > d, and the trapezoidal rule gives the scatterer at the cut
    # x_i (lag d) half its weight, which keeps the error O(h²) despite the step of the Heaviside.
    running_max = np.maximum.accumulate(waveform)
    previous = np.concatenate([[-np.inf], running_max[:-1]])
    running_arg = np.maximum.accumulate(np.where(waveform > previous, np.arange(waveform_cells), 0))
    targets = np.arange(target_cells)
    before = np.concatenate([[0.0], running_max[: target_cells - 1]])
    before_arg = np.concatenate([[0], running_arg[: target_cells - 1]])
    offsets = np.arange(pulse_cells)
    samples = targets[:, None] + offsets[None, :]
    partial = 0.5 * (tail[samples, offsets[None, :]] + tail[samples, offsets[None, :] + 1])
    partial_arg = np.argmax(partial, axis=1)
    partial_max = partial[targets, partial_arg]
    use_partial = partial_max > before
    max_power = np.where(use_partial, partial_max, before)
    max_arg = np.where(use_partial, targets + partial_arg, before_arg)
    half_pulse = 0.5 * pulse_cells * step
    return FogProfile(
        mor_m=float(mor_m), extinction_per_m=alpha, backscatter_per_m_sr=beta, step_m=step,
        ranges_m=x - half_pulse, power=waveform, target_ranges_m=x[:target_cells],
        max_power_before=max_power, max_power_range_m=np.maximum(max_arg * step - half_pulse, 0.0),
    )


def fog_backscatter_profile(mor_m: float, max_range_m: float,
                            step_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Apparent ranges and the fog-only received power P_soft(R) ([F5], no hard target), in
    units of C_A·P_0; see :func:`fog_profile` for the truncated maxima used per ray."""
    profile = fog_profile(float(mor_m), float(max_range_m), float(step_m))
    return profile.ranges_m.copy(), profile.power.copy()


@dataclass(frozen=True)
class FogResult:
    """A scan after the weather model. ``valid``: a return is detected; ``ranges``/``power``: its range
    and power (for rays without a return the input range is passed through and the power is 0);
    ``replaced``: the detected return is the fog's (or a rain drop's), not the target's;
    ``lost``: the ray had a hard return before and has none now."""

    ranges: np.ndarray
    valid: np.ndarray
    power: np.ndarray
    replaced: np.ndarray
    lost: np.ndarray


def _attenuation(two_alpha: float, ranges: np.ndarray) -> np.ndarray:
    return exactmath.exp(-two_alpha * ranges)


def apply_lidar_fog(ranges: np.ndarray, valid: np.ndarray, power: np.ndarray, mor_m: float,
                    threshold: float, rng: np.random.Generator, *, max_range_m: float = 30.0,
                    range_jitter_m: float = 0.0, profile: FogProfile | None = None,
                    calibration: str = "release") -> FogResult:
    """Hahner's fog model on a scan of any shape.

    1. Hard return attenuated by the two-way transmission ``exp(−2 α R_0)`` ([F4]).
    2. Soft return: the maximum of the fog response truncated at R_0 ([F5]; rays without a
       target see the fog up to ``max_range_m``), from the cached :func:`fog_profile` at the grid
       range nearest R_0 (Hahner's release looks up the nearest 0.1 m).
    3. If the soft return is stronger the ray returns the fog: the apparent range of the maximum and
       its power ([F7]); otherwise the attenuated hard return.
    4. Anything below ``threshold`` is lost.

    Range noise: Hahner's release scales the fog point by ``R_0 / U(R_0 − 10, R_0 + 10)`` (their
    "v1"), a heuristic outside the paper's equations that is undefined for R_0 ≤ 10 m and for rays
    without a target. Here the fog return gets ``U(0, range_jitter_m)`` added (default 0: the
    model's own peak range). One uniform is drawn per ray whatever the settings, so the draws stay
    aligned.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    power = np.asarray(power, dtype=np.float64)
    if profile is None:
        profile = fog_profile(float(mor_m), float(max(max_range_m, 1.0)))
    jitter = rng.random(ranges.shape)
    last = profile.target_ranges_m.shape[0] - 1
    safe_ranges = np.where(valid, ranges, 0.0)
    cell = np.where(valid, np.clip(np.rint(safe_ranges / profile.step_m), 0, last), last).astype(np.intp)
    if calibration == "release":
        # the release's fog_response · I · R_0² · β/β_0 (its integral over time: ours × 2/c)
        scale = (2.0 / SPEED_OF_LIGHT_M_S) * math.pi / RELEASE_TARGET_REFLECTIVITY
        soft_power = np.where(valid, profile.max_power_before[cell] * scale * power * safe_ranges
                              * safe_ranges, 0.0)
    elif calibration == "physical":
        soft_power = profile.max_power_before[cell]
    else:
        raise ValueError(f"calibration: 'release' or 'physical', not {calibration!r}")
    soft_range = profile.max_power_range_m[cell] + range_jitter_m * jitter
    hard_power = np.where(valid, power * _attenuation(2.0 * profile.extinction_per_m, safe_ranges), 0.0)
    fog_wins = soft_power > hard_power
    new_power = np.where(fog_wins, soft_power, hard_power)
    detected = new_power >= threshold
    return FogResult(
        ranges=np.where(detected, np.where(fog_wins, soft_range, ranges), ranges),
        valid=detected,
        power=np.where(detected, new_power, 0.0),
        replaced=detected & fog_wins,
        lost=valid & ~detected,
    )


def marshall_palmer_slope(rate_mmh: float) -> float:
    """Λ = 4.1 R^−0.21 in 1/mm (Marshall & Palmer 1948), R in mm/h."""
    return 4.1 * _scalar_exp(-0.21 * _scalar_log(float(rate_mmh)))


def _standard_normal(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Box–Muller from two uniforms in [0, 1): exact on every CPU, unlike numpy's ziggurat tails."""
    radius = np.sqrt(-2.0 * exactmath.log(1.0 - u1))
    return radius * exactmath.cos(2.0 * np.pi * u2)


def apply_lidar_rain(ranges: np.ndarray, valid: np.ndarray, power: np.ndarray, rate_mmh: float,
                     threshold: float, rng: np.random.Generator, min_range_m: float = 0.1, *,
                     max_range_m: float = 30.0, extinction_per_m: float | None = None,
                     drop_backscatter_ratio: float = BACKSCATTER_TIMES_MOR / math.log(20.0),
                     drop_step_m: float = 0.1, crossover_start_m: float = CROSSOVER_START_M,
                     crossover_end_m: float = CROSSOVER_END_M) -> FogResult:
    """Rain on a scan of any shape: Goodin's attenuation and noise plus single-drop returns.

    Target: power × ``exp(−2 α R_0)`` with ``α = 0.01 R^0.6`` (Goodin, [R1]; ``extinction_per_m``
    overrides it), range + ``N(0, σ²)`` with ``σ = 0.02 R_0 (1 − exp(−R))²`` (Goodin, [R2]).

    Drops (LISA's Monte-Carlo idea, in closed form): a drop of diameter D at range r inside the beam
    of diameter ``d(r) = d_exit + θ r`` (VLP-16 data sheet) intercepts ``(D/d(r))²`` of it; with
    extinction efficiency 2 (large spheres), the backscatter-to-extinction ratio κ (default Hahner's
    fog ratio 0.046/ln 20 sr⁻¹) and the receiver overlap ξ(r) of the fog model it returns
    ``P_drop = 2 κ ξ(r) (D/d(r))² exp(−2 α r)/r²``. Drops whose echo beats
    ``q = max(attenuated target, threshold)`` need ``D ≥ D_min(r) = d(r) r sqrt(q exp(2 α r)/(2 κ ξ(r)))``;
    Marshall-Palmer drops (cut at 6 mm) in the beam form a Poisson process along the ray with rate
    ``λ(r) = π d(r)²/4 · N_0/Λ · (exp(−Λ D_min) − exp(−Λ D_max))`` per metre. The nearest such drop
    in ``[min_range_m, R_0)`` (or up to ``max_range_m`` for rays without target) gives the return:
    its range solves ``∫λ = E`` with ``E = −ln U``, its diameter is drawn from the truncated
    exponential above D_min. The integral is a left Riemann sum on steps of ``drop_step_m``.

    Draws: four uniforms per ray (noise ×2, drop range, drop size), always.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    power = np.asarray(power, dtype=np.float64)
    uniforms = rng.random((4,) + ranges.shape)
    alpha = rain_extinction(rate_mmh) if extinction_per_m is None else float(extinction_per_m)
    rate = float(rate_mmh)
    safe_ranges = np.where(valid, ranges, 0.0)
    hard_power = np.where(valid, power * _attenuation(2.0 * alpha, safe_ranges), 0.0)
    growth = 1.0 - _scalar_exp(-rate) if rate > 0.0 else 0.0
    sigma = 0.02 * safe_ranges * growth * growth
    noisy_ranges = safe_ranges + sigma * _standard_normal(uniforms[0], uniforms[1])

    drop_hit = np.zeros(ranges.shape, dtype=bool)
    drop_range = np.zeros(ranges.shape)
    drop_power = np.zeros(ranges.shape)
    if rate > 0.0:
        slope = marshall_palmer_slope(rate)
        flat = ranges.ravel().shape[0]
        q = np.maximum(hard_power, threshold).ravel()
        end = np.where(valid, ranges, max_range_m).ravel()
        first = max(float(min_range_m), float(crossover_start_m))
        cell_start = first + drop_step_m * np.arange(int(math.ceil((max_range_m - first) / drop_step_m)))
        # Each cell's drop rate is taken at its midpoint (midpoint rule for the integral of λ).
        middle = cell_start + 0.5 * drop_step_m
        beam_mm = BEAM_EXIT_DIAMETER_MM + BEAM_DIVERGENCE_RAD * 1000.0 * middle
        overlap = crossover(middle, crossover_start_m, crossover_end_m)
        reach = beam_mm * middle * np.sqrt(exactmath.exp(2.0 * alpha * middle)
                                            / (2.0 * drop_backscatter_ratio * np.maximum(overlap, 1e-300)))
        # Cells where not even a 6 mm drop beats the threshold (too far, or unseen by the receiver)
        # cannot hold a return; the search keeps only the others.
        possible = (overlap > 0.0) & (reach * math.sqrt(float(threshold)) < MAX_DROP_DIAMETER_MM)
        cell_start, beam_mm, reach = cell_start[possible], beam_mm[possible], reach[possible]
        if cell_start.shape[0] > 0:
            rows = np.arange(flat)
            d_min = np.minimum(reach[None, :] * np.sqrt(q)[:, None], MAX_DROP_DIAMETER_MM)
            tail_max = _scalar_exp(-slope * MAX_DROP_DIAMETER_MM)
            density = np.maximum(exactmath.exp(-slope * d_min) - tail_max, 0.0)
            beam_m = beam_mm * 1e-3
            beam_area_m2 = np.pi * (beam_m * beam_m) / 4.0
            rate_per_m = (beam_area_m2 * (MARSHALL_PALMER_N0 / slope))[None, :] * density
            # The target (or the end of the sensor's range) cuts the last cell short.
            length = np.clip(end[:, None] - cell_start[None, :], 0.0, drop_step_m)
            count = rate_per_m * length
            cumulative = np.cumsum(count, axis=1)
            target_count = -exactmath.log(1.0 - uniforms[2].ravel())
            hit = cumulative[:, -1] > target_count
            cell = np.argmax(cumulative > target_count[:, None], axis=1)
            before = np.where(cell > 0, cumulative[rows, np.maximum(cell - 1, 0)], 0.0)
            cell_count = count[rows, cell]
            safe_count = np.where(cell_count > 0.0, cell_count, 1.0)
            fraction = np.clip((target_count - before) / safe_count, 0.0, 1.0)
            r_hit = cell_start[cell] + length[rows, cell] * fraction
            # Diameter: the exponential distribution truncated to [D_min(r_hit), D_max], so the echo
            # beats q by construction.
            beam_hit = BEAM_EXIT_DIAMETER_MM + BEAM_DIVERGENCE_RAD * 1000.0 * r_hit
            overlap_hit = np.maximum(crossover(r_hit, crossover_start_m, crossover_end_m), 1e-300)
            d_need = beam_hit * r_hit * np.sqrt(q * _attenuation(-2.0 * alpha, r_hit)
                                                / (2.0 * drop_backscatter_ratio * overlap_hit))
            d_low = np.minimum(d_need, MAX_DROP_DIAMETER_MM)
            span = 1.0 - exactmath.exp(-slope * (MAX_DROP_DIAMETER_MM - d_low))
            diameter = d_low - exactmath.log(1.0 - uniforms[3].ravel() * span) / slope
            ratio = diameter / beam_hit
            echo = (2.0 * drop_backscatter_ratio * overlap_hit * ratio * ratio
                    * _attenuation(2.0 * alpha, r_hit) / (r_hit * r_hit))
            drop_hit = (hit & (d_need < MAX_DROP_DIAMETER_MM)).reshape(ranges.shape)
            drop_range = r_hit.reshape(ranges.shape)
            drop_power = echo.reshape(ranges.shape)

    target_detected = valid & (hard_power >= threshold)
    detected = drop_hit | target_detected
    return FogResult(
        ranges=np.where(drop_hit, drop_range, np.where(target_detected, noisy_ranges, ranges)),
        valid=detected,
        power=np.where(drop_hit, drop_power, np.where(target_detected, hard_power, 0.0)),
        replaced=drop_hit,
        lost=valid & ~detected,
    )
