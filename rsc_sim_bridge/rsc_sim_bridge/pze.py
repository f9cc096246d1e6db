"""Synthesis of the piezoelectric (PzE) pad signals at 10 kHz from the physics state.

One channel per phalanx pad (PAD_NAMES order). Each physics step (1 ms) produces
``samples_per_step`` samples per channel. The model and the physics behind every term
are described in the package README ("PzE model"); in short, the charge-amplifier output
of a PVDF layer is the sum of

* the stress rate of the normal and shear load on the pad (quasi-static loading),
* slip-induced friction vibration: a texture tone at slip speed / texture wavelength
  and stick-slip bursts (Poisson events, rate proportional to the slip speed, amplitude
  to the normal load) ringing the pad/phalanx resonances, plus sparse micro-slip bursts
  when the load nears the friction limit (incipient slip),
* confounders: finger motion (broadband tendon/gear noise, motor cogging tone, gear
  clicks), actuation noise (torque ripple, transients of commanded torque steps), the
  traction motor (PWM tone, cogging tone at slide speed, broadband noise) transmitted
  through the object to the pads in contact, impacts when contacts make or break,
  environmental ticks, mains hum and amplifier noise,
* mechanical cross-talk between pads of a finger and, weaker, across the palm,

then band-limited to [band_low, band_high] (Butterworth), saturated and quantized.
ROS-free; all parameters are fields of :class:`PzeParams` and every draw comes from one
seeded generator.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
from scipy.signal import butter, sos2tf, tf2ss

from rsc_description.hand import JOINT_NAMES, PAD_NAMES

N_PADS = len(PAD_NAMES)


def _hum_table(fs: float, freq: float, n: int) -> tuple[int, int]:
    """(steps, periods): the fewest whole hum periods that span a whole number of ``n``-sample
    steps, within 1 s; else one period rounded to whole steps."""
    per_step = freq * n / fs  # hum periods per step
    for steps in range(1, max(1, round(fs / n)) + 1):
        periods = round(per_step * steps)
        if periods >= 1 and abs(per_step * steps - periods) < 1e-9 * steps:
            return steps, periods
    return max(1, round(fs / freq / n)), 1


@dataclass
class PzeParams:
    """Parameters of the PzE model (units in brackets)."""

    sample_rate: float = 10000.0  # [Hz]
    band_low: float = 30.0  # [Hz] lower band edge (charge amplifier high-pass)
    band_high: float = 2500.0  # [Hz] upper band edge (anti-aliasing)
    filter_order: int = 2  # Butterworth order per band edge
    full_scale: float = 5.0  # [V] amplifier saturation (+/-)
    adc_bits: int = 16  # ADC resolution over +/- full_scale
    amp_noise: float = 1.5e-3  # [V] rms amplifier noise (white, then band-limited)
    adc_noise: float = 2e-4  # [V] rms noise after the band filter
    hum_amplitude: float = 4e-4  # [V] mains hum
    hum_freq: float = 50.0  # [Hz]
    # Quasi-static loading
    k_normal_rate: float = 1.5e-3  # [V/(N/s)] normal stress rate
    k_shear_rate: float = 1.0e-3  # [V/(N/s)] shear stress rate
    force_smoothing: float = 0.002  # [s] elastomer time constant applied to the contact force
    # Slip: texture tone
    texture_wavelength: tuple[float, float] = (0.15e-3, 0.35e-3)  # [m] per-pad range
    texture_gain: float = 0.012  # [V/N] tone amplitude per newton of normal load at full speed
    texture_v0: float = 0.004  # [m/s] speed at which the tone reaches half amplitude
    # Slip: stick-slip bursts
    stickslip_spacing: float = 0.25e-3  # [m] mean slip travel between events
    stickslip_gain: float = 0.035  # [V/N] burst peak per newton of normal load
    # Incipient slip (micro-slips when |f_t| nears mu f_n)
    incipient_ratio: float = 0.8  # [1] load ratio |f_t|/(mu f_n) where micro-slips start
    incipient_rate: float = 80.0  # [1/s] micro-slip rate at the friction limit
    incipient_gain: float = 0.01  # [V/N]
    # Impacts (contact make/break, sudden load changes)
    impact_gain: float = 0.02  # [V/N] per newton of normal-force jump within one step
    impact_threshold: float = 0.15  # [N] jump below which no impact transient is emitted
    # Finger motion and actuation
    motion_noise_gain: float = 0.008  # [V/(rad/s)] broadband tendon/gear noise
    motor_tone_gain: float = 0.004  # [V/(rad/s)] motor cogging tone, saturating at 2 rad/s
    motor_tone_per_rad: float = 380.0  # [Hz/(rad/s)] cogging frequency per joint speed
    gear_click_per_rad: float = 30.0  # [1/rad] gear-mesh clicks per radian of joint travel
    gear_click_gain: float = 0.01  # [V]
    actuation_noise: float = 1.5e-3  # [V] rms torque-ripple noise at full torque on every joint
    torque_step_gain: float = 0.1  # [V/(N m)] transient per N m of torque change in one step
    # Traction motor (bench)
    bench_pwm_freq: float = 1250.0  # [Hz]
    bench_pwm_gain: float = 4e-4  # [V/N] per newton of traction on a loaded pad
    bench_cog_per_m: float = 2400.0  # [1/m] cogging events per metre of slide travel
    bench_cog_gain: float = 0.01  # [V] cogging tone amplitude at >= 20 mm/s
    bench_noise_gain: float = 2e-4  # [V/N] broadband motor noise per newton of traction
    # Environment, cross-talk, resonances
    tick_rate: float = 2.0  # [1/s] random environmental ticks per channel
    tick_gain: float = 0.004  # [V]
    crosstalk_finger: float = 0.25  # [1] coupling between pads of one finger
    crosstalk_palm: float = 0.04  # [1] coupling between fingers through the palm
    resonance_hz: tuple[float, float] = (800.0, 1900.0)  # [Hz] per-pad mode range
    resonance_q: float = 6.0  # [1] quality factor of the pad/phalanx modes
    kernel_ms: float = 8.0  # [ms] length of a burst's impulse response

    @classmethod
    def from_dict(cls, d: dict | None) -> PzeParams:
        names = {f.name for f in fields(cls)}
        bad = set(d or {}) - names
        if bad:
            raise ValueError(f"unknown PzE parameters {sorted(bad)}; known: {sorted(names)}")
        p = cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in (d or {}).items()})
        if p.band_high >= 0.5 * p.sample_rate or p.band_low <= 0 or p.band_low >= p.band_high:
            raise ValueError(f"PzE band [{p.band_low}, {p.band_high}] Hz invalid at {p.sample_rate} Hz")
        return p

    def as_dict(self) -> dict:
        return asdict(self)


def _finger_of_pad() -> np.ndarray:
    return np.array([int(n[1]) for n in PAD_NAMES])


class PzeSynth:
    """Stateful PzE synthesizer (one instance per simulation).

    Parameters
    ----------
    params : PzeParams
    dt : float
        Physics step [s]; ``sample_rate * dt`` must be an integer.
    seed : int
    tau_limit : ndarray, shape (14,)
        [N m] joint torque limits (to scale actuation noise).
    """

    def __init__(self, params: PzeParams, dt: float, seed: int, tau_limit: np.ndarray) -> None:
        self.p = params
        n = params.sample_rate * dt
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(f"sample_rate * time_step must be a positive integer, got {n}")
        self.n = round(n)
        self.dt = dt
        self.fs = params.sample_rate
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9E3779B9]))
        r = self.rng
        self.sample_index = 0
        self.finger = _finger_of_pad()
        self.joint_finger = np.array([int(nm[1]) for nm in JOINT_NAMES])
        self.tau_limit = np.asarray(tau_limit, dtype=float)
        # Per-pad constants drawn once.
        lo, hi = params.texture_wavelength
        self.wavelength = r.uniform(lo, hi, N_PADS)
        flo, fhi = params.resonance_hz
        f1 = r.uniform(flo, fhi, N_PADS)
        f2 = f1 * r.uniform(1.6, 2.3, N_PADS)
        k = round(params.kernel_ms * 1e-3 * self.fs)
        tt = np.arange(k) / self.fs
        kern = np.zeros((N_PADS, k))
        for c in range(N_PADS):
            for f, w in ((f1[c], 1.0), (min(f2[c], 0.45 * self.fs), 0.5)):
                kern[c] += w * np.exp(-np.pi * f * tt / params.resonance_q) * np.sin(2 * np.pi * f * tt)
        kern /= np.abs(kern).max(axis=1, keepdims=True)
        self.kernel = kern  # (12, K)
        self.K = k
        self.future = np.zeros((k + self.n, N_PADS))
        # Cross-talk mixing (vibration terms): y = x @ M.
        m = np.full((N_PADS, N_PADS), params.crosstalk_palm)
        same = self.finger[:, None] == self.finger[None, :]
        m[same] = params.crosstalk_finger
        np.fill_diagonal(m, 1.0)
        self.mix = m
        self.sos = butter(
            params.filter_order, [params.band_low, params.band_high], btype="bandpass", fs=self.fs, output="sos"
        )
        self._lift_filter()
        self.lsb = 2 * params.full_scale / (2**params.adc_bits)
        # State.
        self.fn_s = np.zeros(N_PADS)
        self.ft_s = np.zeros(N_PADS)
        self.fn_raw = np.zeros(N_PADS)
        self.v_prev = np.zeros(N_PADS)
        self.tex_phase = r.uniform(0, 2 * np.pi, N_PADS)
        self.tone_phase = np.zeros(4)
        self.pwm_phase = 0.0
        self.cog_phase = 0.0
        self.hum_phase = r.uniform(0, 2 * np.pi, N_PADS)
        self.tau_prev = np.zeros(len(JOINT_NAMES))
        self.alpha_f = 1.0 - np.exp(-dt / params.force_smoothing) if params.force_smoothing > 0 else 1.0
        self._s = (np.arange(self.n) + 1) / self.n  # interpolation weights within a step
        self._k1 = np.arange(1, self.n + 1, dtype=float)[None, :]
        self.finger0 = self.finger - 1
        self.joint_to_finger = (self.joint_finger[:, None] == np.arange(1, 5)[None, :]).astype(float)  # (14, 4)
        self.inv_tau_limit = 1.0 / self.tau_limit
        self.inv_wavelength = 1.0 / self.wavelength
        self.two_pi_over_fs = 2 * np.pi / self.fs
        self.inc_scale = 1.0 / max(1e-6, 1 - params.incipient_ratio)
        self.inv_lsb = 1.0 / self.lsb
        self._lam = np.zeros(4 * N_PADS)
        self._lam[3 * N_PADS :] = params.tick_rate * dt
        self._click_amp = np.full(N_PADS, params.gear_click_gain)
        self._tick_amp = np.full(N_PADS, params.tick_gain)
        # Mains hum, tabulated over the fewest whole periods that fill whole steps (60 Hz at
        # 10 kHz in 10-sample steps: 3 periods, 50 steps), so its frequency is the one asked for;
        # a frequency with no such period count within 1 s is rounded to fill whole steps.
        steps, periods = _hum_table(self.fs, params.hum_freq, self.n)
        ph = self.hum_phase + (2 * np.pi * periods / (steps * self.n)) * np.arange(steps * self.n)[:, None]
        self._hum = (params.hum_amplitude * np.sin(ph)).reshape(steps, self.n, N_PADS)
        self._hum_i = 0
        self._g_block = np.zeros((0, 3 * N_PADS + 1))
        self._g_used = 0

    def _lift_filter(self) -> None:
        """Block (lifted) state-space form of the band filter for ``n``-sample blocks.

        For x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k], one block of n samples is
        Y = O X + T U and X' = A^n X + G U, two small matrix products for all channels
        (scipy's sosfilt costs ~100 us per call at this block size).
        """
        a, b, c, d = tf2ss(*sos2tf(self.sos))
        n, m = self.n, a.shape[0]
        pw = [np.eye(m)]
        for _ in range(n):
            pw.append(a @ pw[-1])
        self.f_O = np.array([(c @ pw[i])[0] for i in range(n)])  # (n, m)
        t = np.zeros((n, n))
        for i in range(n):
            t[i, i] = d[0, 0]
            for j in range(i):
                t[i, j] = (c @ pw[i - j - 1] @ b)[0, 0]
        self.f_T = t
        self.f_An = pw[n]
        self.f_G = np.column_stack([(pw[n - 1 - j] @ b)[:, 0] for j in range(n)])  # (m, n)
        self.f_X = np.zeros((m, N_PADS))

    def _filter(self, u: np.ndarray) -> np.ndarray:
        y = self.f_O @ self.f_X + self.f_T @ u
        self.f_X = self.f_An @ self.f_X + self.f_G @ u
        return y

    def _add_events(self, ch: np.ndarray, amp: np.ndarray) -> None:
        if ch.size == 0:
            return
        off = self.rng.integers(0, self.n, ch.size)
        for c, a, o in zip(ch, amp, off, strict=True):
            self.future[o : o + self.K, c] += a * self.kernel[c]

    def step(
        self,
        fn: np.ndarray,
        ft: np.ndarray,
        slip_speed: np.ndarray,
        mu: float | np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        traction: float,
        slide_speed: float,
    ) -> tuple[np.ndarray, int]:
        """Samples of one physics step.

        Parameters
        ----------
        fn : ndarray, shape (12,)
            [N] normal force per pad (0 when not touching).
        ft : ndarray, shape (12,)
            [N] tangential force magnitude per pad.
        slip_speed : ndarray, shape (12,)
            [m/s] relative slip speed per pad (true physics state).
        mu : float or ndarray, shape (12,)
            Coulomb friction coefficient of each pad-object pair.
        qd : ndarray, shape (14,)
            [rad/s] joint velocities.
        tau : ndarray, shape (14,)
            [N m] torques applied this step.
        traction : float
            [N] traction force of the bench motor.
        slide_speed : float
            [m/s] speed of the slide (the object along the traction axis).

        Returns
        -------
        samples : ndarray, shape (samples_per_step, 12), float32
            [V] band-limited, saturated, quantized output.
        first_index : int
            Acquisition index of sample 0.
        """
        p, r, n = self.p, self.rng, self.n
        fn = np.asarray(fn, dtype=float)
        ft = np.asarray(ft, dtype=float)
        v = np.asarray(slip_speed, dtype=float)
        qd = np.asarray(qd, dtype=float)
        tau = np.asarray(tau, dtype=float)
        s = self._s[:, None]
        # One draw of each kind per step, always the same sizes: the random stream does
        # not depend on the physics, only on the seed and the step count.
        if self._g_used >= self._g_block.shape[0]:
            self._g_block = r.standard_normal((100 * n, 3 * N_PADS + 1))
            self._g_used = 0
        gauss = self._g_block[self._g_used : self._g_used + n]
        self._g_used += n
        # 1. Quasi-static stress rate (local, no cross-talk).
        dfn = self.alpha_f * (fn - self.fn_s)
        dft = self.alpha_f * (ft - self.ft_s)
        self.fn_s += dfn
        self.ft_s += dft
        local = (p.k_normal_rate * dfn + p.k_shear_rate * dft) / self.dt
        # 2. Texture tone during slip (frequency and amplitude follow the slip speed).
        if v.any() or self.v_prev.any():
            vv = self.v_prev + s * (v - self.v_prev)  # (n, 12)
            freq = np.minimum(vv * self.inv_wavelength, 0.45 * self.fs)
            phase = self.tex_phase + self.two_pi_over_fs * np.cumsum(freq, axis=0)
            self.tex_phase = np.mod(phase[-1], 2 * np.pi)
            amp = (p.texture_gain * fn) * vv / (vv + p.texture_v0)
            vib = amp * (np.sin(phase) + 0.35 * np.sin(2 * phase + 0.7))
        else:
            vib = np.zeros((n, N_PADS))
        # 3. Bursts: stick-slip, incipient slip, gear clicks, ticks (Poisson), impacts
        #    and torque steps (deterministic triggers).
        speed_f = np.abs(qd) @ self.joint_to_finger  # (4,) sum |qd| per finger
        dtau_f = np.abs(tau - self.tau_prev) @ self.joint_to_finger
        load_f = (np.abs(tau) * self.inv_tau_limit) @ self.joint_to_finger
        pad_speed = speed_f[self.finger0]
        ratio = ft / np.maximum(mu * fn, 1e-9) * (fn > 0.05)
        inc = np.clip((ratio - p.incipient_ratio) * self.inc_scale, 0.0, 1.0)
        self._lam[:N_PADS] = v * (self.dt / p.stickslip_spacing)
        self._lam[N_PADS : 2 * N_PADS] = (p.incipient_rate * self.dt) * inc * inc
        self._lam[2 * N_PADS : 3 * N_PADS] = (p.gear_click_per_rad * self.dt / 3.0) * pad_speed
        cnt = r.poisson(self._lam)
        jump = np.abs(fn - self.fn_raw)
        imp = jump > p.impact_threshold
        step_pad = dtau_f[self.finger0] > 1e-4
        if cnt.any() or imp.any() or step_pad.any():
            amps = np.concatenate((p.stickslip_gain * fn, p.incipient_gain * fn, self._click_amp, self._tick_amp))
            idx = np.repeat(np.arange(4 * N_PADS), cnt)
            ch = idx % N_PADS
            a = amps[idx] * r.uniform(0.4, 1.2, idx.size) * r.choice((-1.0, 1.0), idx.size)
            if imp.any():
                ii = np.flatnonzero(imp)
                ch = np.concatenate((ch, ii))
                a = np.concatenate((a, p.impact_gain * jump[ii] * r.choice((-1.0, 1.0), ii.size)))
            if step_pad.any():
                ii = np.flatnonzero(step_pad)
                ch = np.concatenate((ch, ii))
                a = np.concatenate((a, p.torque_step_gain * dtau_f[self.finger0[ii]] * r.uniform(0.6, 1.0, ii.size)))
            self._add_events(ch, a)
        vib += self.future[:n]
        self.future[:-n] = self.future[n:]
        self.future[-n:] = 0.0
        # 4. Finger motion and actuation: broadband noise and cogging tone per finger.
        sigma = p.motion_noise_gain * pad_speed + p.actuation_noise * load_f[self.finger0]
        vib += sigma * gauss[:, :N_PADS]
        if speed_f.max() > 1e-6:  # below, the tone is under a thousandth of an ADC step
            tph = self.tone_phase[:, None] + (self.two_pi_over_fs * p.motor_tone_per_rad) * speed_f[:, None] * self._k1
            self.tone_phase = np.mod(tph[:, -1], 2 * np.pi)
            tone = (p.motor_tone_gain * np.minimum(speed_f, 2.0))[:, None] * np.sin(tph)  # (4, n)
            vib += tone.T[:, self.finger0]
        # 5. Traction motor, through the object into the loaded pads.
        total = fn.sum()
        if total > 1e-6:
            w = self._k1[0] / self.fs
            pwm = np.sin(self.pwm_phase + (2 * np.pi * p.bench_pwm_freq) * w)
            self.pwm_phase = float(np.mod(self.pwm_phase + 2 * np.pi * p.bench_pwm_freq * n / self.fs, 2 * np.pi))
            f_cog = abs(slide_speed) * p.bench_cog_per_m
            cog = np.sin(self.cog_phase + (2 * np.pi * f_cog) * w)
            self.cog_phase = float(np.mod(self.cog_phase + 2 * np.pi * f_cog * n / self.fs, 2 * np.pi))
            a_cog = p.bench_cog_gain * min(abs(slide_speed) / 0.02, 1.0)
            bench = (
                p.bench_pwm_gain * abs(traction) * pwm + a_cog * cog + p.bench_noise_gain * abs(traction) * gauss[:, -1]
            )
            vib += bench[:, None] * (fn / total)
        # 6. Cross-talk, amplifier noise, hum, band limit, ADC.
        x = vib @ self.mix
        x += local
        x += p.amp_noise * gauss[:, N_PADS : 2 * N_PADS]
        x += self._hum[self._hum_i]
        self._hum_i = (self._hum_i + 1) % len(self._hum)
        y = self._filter(x)
        y += p.adc_noise * gauss[:, 2 * N_PADS : 3 * N_PADS]
        np.clip(y, -p.full_scale, p.full_scale - self.lsb, out=y)
        y = np.round(y * self.inv_lsb) * self.lsb
        first = self.sample_index
        self.sample_index += n
        self.v_prev = v.copy()
        self.fn_raw = fn.copy()
        self.tau_prev = tau.copy()
        return y.astype(np.float32), first
