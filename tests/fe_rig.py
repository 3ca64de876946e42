"""An independent finite-element rig of the two-link arm, for tests and measured figures.

Written for the tests, independently of the project's simulator, modal model and state space
(``flexarm.simulate``, ``flexarm.modes``, ``flexarm.statespace``, ``flexarm.fem``): it reads
Table 2 from the package's data file and builds everything else here, so that the
identification is tried on data the project did not make.

The model (docs/model.md): each link an Euler-Bernoulli beam of Hermite-cubic elements in
absolute transverse coordinates; the shoulder hub rigid (rotation psi0; beam 1 clamped to it
at radius o_h1); the elbow locked, one rigid body (mass m_t1 at its axis E, rotary inertia
I_t1), beam 1's tip o_t1 before E, beam 2's root o_h2 after it at the elbow angle theta2;
link 2 and the payload translating along link 2's axis with E (u_a = v_E sin theta2); the
payload (m_t2, I_t2) o_t2 beyond beam 2's tip. The shoulder DC servo under proportional
control is a spring k = N_g K_m K_P / R_a and a damper c = N_g^2 (K_m K_b / R_a + c_v) on
psi0, and the injected voltage v drives the hub with torque (N_g K_m / R_a) v (eqs. A1-A3 of
the paper's appendix). A light Kelvin-Voigt loss ``beta`` K on the beams (the rig's own,
which the project's model does not have) damps the high element modes that would otherwise
ring undamped into the band by aliasing.

The record: a white-noise voltage held over each 10 ms sample (a DAC), exact zero-order-hold
discretisation of the continuous closed loop (``scipy.signal.cont2discrete``), tip
acceleration through the DAQ's analogue anti-alias lowpass (6th-order Butterworth at 30 Hz,
part of the continuous system that is discretised), sampled at 100 Hz, plus white
accelerometer noise. Without that filter the beams' element modes near 100 Hz alias into the
band (a lightly damped pole at 2.4-2.6 Hz, measured): every real DAQ has one. The log header
states neither the filter nor the gain. The reference is the closed loop's own eigenvalues
(the filter's poles, at 30 Hz, are not modes of the arm).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.signal

KP_V_PER_RAD = 8.7
SAMPLE_RATE_HZ = 100.0
DURATION_S = 600.0
ACCEL_NOISE_RMS = 2e-4          # accelerometer noise [m/s^2]
VOLTAGE_RMS = 1.0               # injected voltage [V]
ANGLES_DEG = (0.0, 30.0, 60.0, 90.0)
N_ELEMENTS = 12                 # per link: mode 3 within 1.5e-6 relative of 24 elements
ANTI_ALIAS = (6, 30.0)          # analogue Butterworth lowpass on the accelerometer (order, Hz)
KELVIN_VOIGT_S = 2e-6           # beta of the beams' loss modulus, E* = E (1 + i w beta) [s]


def table2() -> dict:
    """Table 2 as the package ships it (the data file, not the project's parameter code)."""
    text = resources.files("flexarm").joinpath("data/table2.toml").read_text()
    return tomllib.loads(text)


def _beam(ei: float, mass_per_length: float, length: float, n: int):
    """Stiffness and consistent mass of a uniform beam, nodal dofs (w, w') at n + 1 nodes."""
    h = length / n
    k = ei / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                              [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    m = mass_per_length * h / 420 * np.array(
        [[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
         [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    size = 2 * (n + 1)
    kk, mm = np.zeros((size, size)), np.zeros((size, size))
    for e in range(n):
        s = slice(2 * e, 2 * e + 4)
        kk[s, s] += k
        mm[s, s] += m
    return kk, mm


@dataclass(frozen=True)
class Rig:
    """The continuous closed loop x' = A x + B v, a = C x + D v (tip acceleration)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    theta2_deg: float

    def poles(self) -> np.ndarray:
        """Closed-loop poles with Im > 0, by frequency [rad/s]."""
        lam = np.linalg.eigvals(self.a)
        lam = lam[lam.imag > 0]
        return lam[np.argsort(np.abs(lam))]

    def frequencies_hz(self, n: int = 3) -> np.ndarray:
        """Undamped natural frequencies |s| / 2 pi of the first n closed-loop modes [Hz]."""
        return np.abs(self.poles()[:n]) / (2 * math.pi)

    def damping_ratios(self, n: int = 3) -> np.ndarray:
        p = self.poles()[:n]
        return -p.real / np.abs(p)


def build_rig(theta2_deg: float, *, kp: float = KP_V_PER_RAD, n_elements: int = N_ELEMENTS,
              beta_s: float = KELVIN_VOIGT_S, tip_inertia1_factor: float = 1.0) -> Rig:
    """The finite-element closed loop at the elbow angle ``theta2_deg`` [deg]."""
    t = table2()
    l1, l2, m1, m2 = t["link1"], t["link2"], t["motor1"], t["motor2"]
    del m2  # the elbow is locked: its servo is not in this model
    th = math.radians(theta2_deg)
    k1, mb1 = _beam(l1["flexural_rigidity"], l1["beam_mass"] / l1["length"], l1["length"],
                    n_elements)
    k2, mb2 = _beam(l2["flexural_rigidity"], l2["beam_mass"] / l2["length"], l2["length"],
                    n_elements)
    n1, n2 = k1.shape[0], k2.shape[0]
    # global dofs: psi0, beam 1 nodes 1..n (w, w'), beam 2 nodes 1..n (w, w')
    ng = 1 + (n1 - 2) + (n2 - 2)
    t1 = np.zeros((n1, ng))                      # beam 1 local dofs from the global ones
    t1[0, 0] = l1["hub_offset"]                  # w1(0) = o_h1 psi0
    t1[1, 0] = 1.0                               # w1'(0) = psi0
    t1[2:, 1:n1 - 1] = np.eye(n1 - 2)
    w1l, psi1 = t1[n1 - 2], t1[n1 - 1]           # beam 1 tip deflection and rotation rows
    v_e = w1l + l1["tip_offset"] * psi1          # elbow axis, across link 1
    t2 = np.zeros((n2, ng))
    t2[0] = v_e * math.cos(th) + l2["hub_offset"] * psi1    # w2(0)
    t2[1] = psi1                                             # w2'(0) = psi1 (locked)
    t2[2:, n1 - 1:] = np.eye(n2 - 2)
    u_a = v_e * math.sin(th)                     # axial motion of link 2 and the payload
    w_p = t2[n2 - 2] + l2["tip_offset"] * t2[n2 - 1]        # payload centre, across link 2
    slope2 = t2[n2 - 1]
    hub = np.zeros(ng)
    hub[0] = 1.0

    stiff = t1.T @ k1 @ t1 + t2.T @ k2 @ t2
    mass = t1.T @ mb1 @ t1 + t2.T @ mb2 @ t2
    mass += l1["hub_inertia"] * np.outer(hub, hub)
    mass += l1["tip_mass"] * np.outer(v_e, v_e)
    mass += tip_inertia1_factor * l1["tip_inertia"] * np.outer(psi1, psi1)
    mass += (l2["beam_mass"] + l2["tip_mass"]) * np.outer(u_a, u_a)
    mass += l2["tip_mass"] * np.outer(w_p, w_p) + l2["tip_inertia"] * np.outer(slope2, slope2)

    gain = m1["gear_ratio"] * m1["torque_constant"] / m1["armature_resistance"]   # [N m / V]
    k_servo = gain * kp
    c_servo = m1["gear_ratio"] ** 2 * (m1["torque_constant"] * m1["back_emf_constant"]
                                       / m1["armature_resistance"] + m1["viscous_friction"])
    k_total = stiff + k_servo * np.outer(hub, hub)
    damp = beta_s * stiff + c_servo * np.outer(hub, hub)
    force = gain * hub                                         # generalised force per volt

    minv_k = np.linalg.solve(mass, k_total)
    minv_c = np.linalg.solve(mass, damp)
    minv_b = np.linalg.solve(mass, force)
    a = np.block([[np.zeros((ng, ng)), np.eye(ng)], [-minv_k, -minv_c]])
    b = np.concatenate([np.zeros(ng), minv_b])[:, None]
    c = np.concatenate([-w_p @ minv_k, -w_p @ minv_c])[None, :]
    d = np.array([[w_p @ minv_b]])
    return Rig(a=a, b=b, c=c, d=d, theta2_deg=theta2_deg)


@dataclass(frozen=True)
class RigRecord:
    time_s: np.ndarray
    voltage_v: np.ndarray
    tip_accel_m_s2: np.ndarray
    rig: Rig
    seed: int


def record(theta2_deg: float, seed: int, *, duration_s: float = DURATION_S,
           sample_rate_hz: float = SAMPLE_RATE_HZ, accel_noise_rms: float = ACCEL_NOISE_RMS,
           rig: Rig | None = None) -> RigRecord:
    """A record of the rig: held white-noise voltage in, noisy tip acceleration out."""
    rig = build_rig(theta2_deg) if rig is None else rig
    dt = 1.0 / sample_rate_hz
    order, corner_hz = ANTI_ALIAS
    af, bf, cf, _ = scipy.signal.zpk2ss(*scipy.signal.butter(order, 2 * math.pi * corner_hz,
                                                             analog=True, output="zpk"))
    nx, nf = rig.a.shape[0], af.shape[0]
    a = np.block([[rig.a, np.zeros((nx, nf))], [bf @ rig.c, af]])
    b = np.vstack([rig.b, bf @ rig.d])
    c = np.hstack([np.zeros((1, nx)), cf])
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((a, b, c, np.zeros((1, 1))), dt,
                                                   method="zoh")
    rng = np.random.default_rng(seed)
    n = round(duration_s * sample_rate_hz)
    n_warm = round(200.0 * sample_rate_hz)   # the loop settles before logging (mode 1: 76 s)
    v = VOLTAGE_RMS * rng.standard_normal(n + n_warm)
    # modal form of the discrete system: one complex first-order filter per eigenvalue
    lam, vec = scipy.linalg.eig(ad)
    bm = np.linalg.solve(vec, bd[:, 0])
    cm = cd[0] @ vec
    y = np.zeros(n + n_warm)
    for j in range(lam.size):
        if lam[j].imag < 0:
            continue
        z = scipy.signal.lfilter([0.0, 1.0], [1.0, -lam[j]], bm[j] * v)
        y += (2.0 if lam[j].imag > 0 else 1.0) * (cm[j] * z).real
    y += dd[0, 0] * v
    y = y[n_warm:] + accel_noise_rms * rng.standard_normal(n)
    return RigRecord(time_s=np.arange(n) * dt, voltage_v=v[n_warm:], tip_accel_m_s2=y,
                     rig=rig, seed=seed)


def write_log(rec: RigRecord, path: Path) -> Path:
    """The record in the project's log format: elbow angle and rate in the header, no gain."""
    lines = [f"# elbow_angle_deg: {rec.rig.theta2_deg:g}",
             f"# sample_rate_hz: {1.0 / (rec.time_s[1] - rec.time_s[0]):g}",
             "# finite-element rig of tests/fe_rig.py, seed " + str(rec.seed),
             "time_s,voltage_v,tip_accel_m_s2"]
    body = np.column_stack([rec.time_s, rec.voltage_v, rec.tip_accel_m_s2])
    with open(path, "w") as handle:
        handle.write("\n".join(lines) + "\n")
        np.savetxt(handle, body, fmt=["%.2f", "%.9g", "%.9g"], delimiter=",")
    return path
