"""One meteoroid end to end: release on the surface -> FinalState at 25 Rc.

`eject` sets up the state (centre of mass on the surface at +x, at rest, the
given attitude, no spin), checks lift-off, integrates the coupled
translation and rotation with the integrator that `IntegratorSettings.method`
names -- by default DOP853 (`dynamics`) up to `splitting_radius` and the
splitting integrator (`splitting`) beyond, DOP853 all the way, or the
opt-in step-doubling RK4 of `step_doubling` (the paper's kind) -- in
segments of `sample_interval` seconds of simulation time (calling
`on_sample` between segments), and analyses the final spin state.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from . import dynamics, fixed_order, splitting, step_doubling
from .averaging_leg import AveragingLeg, boundary_inside
from .body import Body
from .comet import Comet
from .drag import DEFAULT_TABLE_RESOLUTION, DirectionTable, INTERACTION_COLUMNS, check_interaction
from .errors import PhysicsInputError
from .final_state import FinalState, Outcome, RotationMode
from .gas import GasModel
from .spin import PRINCIPAL_TOLERANCE, rotate, spin_state


@dataclass(frozen=True)
class Release:
    """Where on the orbit the meteoroid leaves: heliocentric distance, true anomaly."""

    r_au: float
    true_anomaly: float = math.nan      # [deg]; NaN when not taken from an orbit


METHODS = ("dop853", "splitting", "rk4", "averaging")
# the settings that change only the method "averaging" (fingerprints of other methods omit them)
AVERAGING_SETTINGS = ("averaging_radius", "averaging_impulse", "averaging_separatrix",
                      "averaging_resonances", "averaging_step")
# surface_steps_per_rotation where a method's settings leave it out: the averaging
# flies the splitting from the surface (docs/studies/averaging.md), the others
# DOP853 inside splitting_radius (0)
SURFACE_STEPS = {"averaging": 20.0}


@dataclass(frozen=True)
class IntegratorSettings:
    rtol: float = 1e-6                  # relative tolerance of the DOP853 (or RK4) step control
    outer_radius: float = 25.0          # end of the flight, in nucleus radii
    max_steps: int = 50_000_000         # -> Outcome.STEP_LIMIT
    max_time: float = 1.0e7             # simulation seconds -> Outcome.TIME_LIMIT
    initial_step: float = 1e-3          # [s]
    table_resolution: int = DEFAULT_TABLE_RESOLUTION
    principal_tolerance: float = PRINCIPAL_TOLERANCE
    # "splitting" (the default) flies DOP853 (rtol, initial_step) up to
    # splitting_radius (in Rc), then the splitting integrator of `splitting`
    # with steps_per_rotation steps per rotation; with
    # surface_steps_per_rotation > 0 the splitting flies from the surface
    # instead, with that many steps per rotation inside splitting_radius (no
    # DOP853 at all; None: the method's default, SURFACE_STEPS); "dop853"
    # flies DOP853 all the way; "rk4" flies the classical RK4 with step
    # doubling to tolerance rtol all the way, its two half steps corrected by
    # their difference / 15 with local_extrapolation (Numerical Recipes'
    # rkqc), nothing projected onto E and L; "averaging" flies the splitting
    # (from the surface by default: SURFACE_STEPS) and, beyond
    # averaging_radius (Rc), the rotation-averaged slow equations of `rotation_averaging` wherever its
    # switch conditions hold (impulse per fast period over |L| below
    # averaging_impulse, the fast period including that of the resonances
    # j / k of spin and precession up to k = averaging_resonances; distance
    # from the separatrix above averaging_separatrix times the impulse of one
    # polhode period),
    # macro steps of averaging_step of the slow time scales
    method: str = "splitting"
    splitting_radius: float = 1.3
    steps_per_rotation: float = 5.0
    surface_steps_per_rotation: Optional[float] = None
    local_extrapolation: bool = True
    averaging_radius: float = 1.3
    averaging_impulse: float = 0.03
    averaging_separatrix: float = 3.0
    averaging_resonances: int = 3
    averaging_step: float = 0.05

    def __post_init__(self):
        if self.method not in METHODS:
            raise PhysicsInputError(f"integrator setting method must be one of "
                                    f"{', '.join(METHODS)}, got {self.method!r}")
        if self.surface_steps_per_rotation is None:
            object.__setattr__(self, "surface_steps_per_rotation",
                               SURFACE_STEPS.get(self.method, 0.0))
        if not isinstance(self.local_extrapolation, bool):
            raise PhysicsInputError(f"integrator setting local_extrapolation must be true or "
                                    f"false, got {self.local_extrapolation!r}")
        checks = (("rtol", self.rtol, 1e-15, 1e-2), ("outer_radius", self.outer_radius, 1.0, 1e3),
                  ("max_steps", self.max_steps, 1, 1e12), ("max_time", self.max_time, 0.0, 1e12),
                  ("initial_step", self.initial_step, 0.0, 1e6),
                  ("table_resolution", self.table_resolution, 2, 1024),
                  ("principal_tolerance", self.principal_tolerance, 0.0, 0.5),
                  ("splitting_radius", self.splitting_radius, 0.0, 1e3),
                  ("steps_per_rotation", self.steps_per_rotation, 1.0, 1e6),
                  ("averaging_radius", self.averaging_radius, 0.0, 1e3),
                  ("averaging_impulse", self.averaging_impulse, 0.0, 1.0),
                  ("averaging_separatrix", self.averaging_separatrix, 0.0, 1e6),
                  ("averaging_step", self.averaging_step, 0.0, 1.0))
        order = self.averaging_resonances
        if not (isinstance(order, (int, float)) and not isinstance(order, bool)
                and float(order).is_integer() and 0 <= order <= 12):
            raise PhysicsInputError(f"integrator setting averaging_resonances must be an integer "
                                    f"from 0 to 12, got {order!r}")
        if self.surface_steps_per_rotation != 0.0:      # 0: DOP853 inside splitting_radius
            checks += (("surface_steps_per_rotation", self.surface_steps_per_rotation, 1.0, 1e6),)
        for name, value, low, high in checks:
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and low < value <= high):
                hint = (" or 0 (DOP853 inside splitting_radius)"
                        if name == "surface_steps_per_rotation" else "")
                if isinstance(value, str):
                    # YAML 1.1 reads 1e-6 (no decimal point) as a string
                    hint = " (a string: in YAML write a number with a decimal point, e.g. 1.0e-6)"
                raise PhysicsInputError(f"integrator setting {name} must be in ({low}, {high}], "
                                        f"got {value!r}{hint}")

    @classmethod
    def from_overrides(cls, overrides=None) -> "IntegratorSettings":
        """The one validator of integrator settings: these overrides on the defaults.

        PhysicsInputError (a ValueError) naming an unknown setting or a bad value.
        """
        overrides = dict(overrides or {})
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise PhysicsInputError(f"unknown integrator setting {unknown[0]!r} "
                             f"(allowed: {', '.join(allowed)})")
        return cls(**overrides)

    def resolved(self) -> dict:
        """Every setting by name, defaults included (what changes a trajectory).

        local_extrapolation only where the method is rk4 and the averaging_*
        settings only where it is averaging, the one method each changes (so
        the fingerprints of other campaigns do not hold them)."""
        settings = dataclasses.asdict(self)
        if self.method != "rk4":
            del settings["local_extrapolation"]
        if self.method != "averaging":
            for name in AVERAGING_SETTINGS:
                del settings[name]
        return settings


@dataclass(frozen=True)
class TrajectorySample:
    """The meteoroid's state at one simulation time (vectors as numpy arrays)."""

    t: float                    # [s] since release
    position: np.ndarray        # comet frame [m]
    velocity: np.ndarray        # comet frame [m s^-1]
    attitude: np.ndarray        # (x, y, z, w), body -> comet
    angular_velocity: np.ndarray  # body frame [rad s^-1]
    force: np.ndarray           # gas force, body frame [N]
    torque: np.ndarray          # gas torque about the CoM, body frame [N m]

    @property
    def linear_velocity_body(self) -> np.ndarray:
        """The velocity expressed in the body frame (R^T v)."""
        x, y, z, w = self.attitude
        return rotate((-x, -y, -z, w), self.velocity)


def random_attitude(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random rotation (Haar measure on SO(3)) as (x, y, z, w)."""
    q = rng.standard_normal(4)
    q /= fixed_order.norm(q)
    return q if q[3] >= 0.0 else -q


def flight_parameters(body: Body, comet: Comet, gas_model: GasModel, interaction: str,
                      release: Release, table: DirectionTable) -> dynamics.FlightRecord:
    u_max, speed, log_density = gas_model.kernel_profile()
    # only this interaction's six coefficients, contiguous: a bicubic lookup
    # then touches half the cache lines (the arithmetic is unchanged)
    column = INTERACTION_COLUMNS[interaction]
    coefficients = np.ascontiguousarray(table.values[..., column:column + 6])
    return dynamics.FlightRecord(
        table=coefficients, column=0, size=float(body.size), mass=float(body.mass),
        inertia=np.ascontiguousarray(body.inertia, dtype=float), mu=float(comet.mu),
        nucleus_radius=float(comet.radius),
        production_flux=float(gas_model.production_flux(release.r_au)),
        u_max=float(u_max), speed=speed, log_density=log_density)


def _sample(t: float, y: np.ndarray, params: dynamics.FlightRecord) -> TrajectorySample:
    wrench = np.empty(6)
    dynamics.body_wrench(y, params, wrench)
    q = y[6:10]
    return TrajectorySample(t=t, position=y[0:3].copy(), velocity=y[3:6].copy(),
                            attitude=np.array([q[1], q[2], q[3], q[0]]),
                            angular_velocity=y[10:13].copy(),
                            force=wrench[:3].copy(), torque=wrench[3:].copy())


def _check_attitude(attitude) -> np.ndarray:
    q = np.asarray(attitude, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(fixed_order.norm(q) - 1.0) > 1e-6:
        raise PhysicsInputError(f"attitude must be a unit quaternion (x, y, z, w), got "
                                f"{attitude!r}")
    return q / fixed_order.norm(q)


def eject(body: Body, comet: Comet, gas_model: GasModel, interaction: str, release: Release,
          attitude, *, shadowing: bool = True, settings: IntegratorSettings = IntegratorSettings(),
          meteoroid_id: int = 0, seed: int = 0, sample_interval: Optional[float] = None,
          on_sample: Optional[Callable[[TrajectorySample], None]] = None,
          table: Optional[DirectionTable] = None, cache_dir=None,
          diagnostics: Optional[dict] = None, initial_motion=None) -> FinalState:
    """Integrate one meteoroid from the surface to `settings.outer_radius` Rc.

    `wall_time` in the result is the only field that is not reproducible.
    A `diagnostics` dict is filled with the integrator's account of the
    flight (`flight_diagnostics`): the drift of E and |L| from their carried
    values, and with method rk4 the rotations flown and the rejected steps.
    `initial_motion` = (velocity, angular velocity), both comet-frame 3-vectors
    [m/s, rad/s], starts the meteoroid moving instead of at rest (e.g.
    co-rotating with the nucleus).
    """
    check_interaction(interaction)
    gas_model.check_release_distance(release.r_au)
    attitude = _check_attitude(attitude)
    if sample_interval is not None and not (math.isfinite(sample_interval) and sample_interval > 0):
        raise PhysicsInputError(f"sample_interval must be positive, got {sample_interval!r}")
    if table is None:
        table = DirectionTable.for_body(body, shadowing, cache_dir, settings.table_resolution)
    started = time.perf_counter()
    params = flight_parameters(body, comet, gas_model, interaction, release, table)
    y = np.zeros(dynamics.STATE_SIZE)
    y[0] = comet.radius
    y[6] = attitude[3]
    y[7:10] = attitude[:3]
    if initial_motion is not None:
        velocity, spin = (np.asarray(v, dtype=float).reshape(3) for v in initial_motion)
        if not (np.all(np.isfinite(velocity)) and np.all(np.isfinite(spin))):
            raise PhysicsInputError(f"initial_motion must be two finite 3-vectors, got "
                                    f"{initial_motion!r}")
        y[3:6] = velocity
        y[10:13] = rotate((-attitude[0], -attitude[1], -attitude[2], attitude[3]), spin)
    dynamics.set_first_integrals(y, params.inertia)     # at rest: E = 0, L = 0
    outer = settings.outer_radius * comet.radius
    rtol = settings.rtol
    atol = np.concatenate([np.full(3, comet.radius * rtol), np.full(3, rtol),
                           np.full(4, rtol), np.full(3, rtol)])

    wrench = np.empty(6)
    dynamics.body_wrench(y, params, wrench)
    radial_force = float(rotate(attitude, wrench[:3])[0])        # e = +x at release
    t, steps = 0.0, 0
    counters = np.zeros(step_doubling.DIAGNOSTICS_SIZE)
    averaged = {}
    if on_sample is not None:
        on_sample(_sample(t, y, params))
    if radial_force <= body.mass * comet.mu / comet.radius ** 2:
        outcome = Outcome.NO_LIFTOFF
    else:
        t, steps, outcome = _fly(y, params, settings, outer, atol, rtol, sample_interval,
                                 on_sample, counters, averaged)
    wall_time = time.perf_counter() - started
    if diagnostics is not None:
        diagnostics.update(flight_diagnostics(y, params.inertia, counters), **averaged)
    return final_state(body, comet, gas_model, interaction, release, shadowing, settings, y, t,
                       steps, outcome, meteoroid_id, seed, wall_time)


def _outcome(status: int, t: float, settings: IntegratorSettings) -> Optional[Outcome]:
    """The flight's outcome after a segment returned `status` at t (None: go on)."""
    if status == dynamics.REACHED_OUTER:
        return Outcome.EJECTED
    if status == dynamics.FELL_BACK:
        return Outcome.FELL_BACK
    if status == dynamics.STEP_LIMIT:
        return Outcome.STEP_LIMIT
    if status == dynamics.FAILED:
        return Outcome.FAILED
    if t >= settings.max_time:
        return Outcome.TIME_LIMIT
    return None


CHUNK_STEPS = 100_000   # accepted steps per compiled call (well under a second)


def flight_diagnostics(y: np.ndarray, inertia: np.ndarray, counters: np.ndarray) -> dict:
    """E(w) / E_carried - 1 and |I w| / |L_carried| - 1 at the end of a flight
    (zero to rounding where the integrator projects onto them), and the rk4
    counters: rotations flown (sum |w| h / 2 pi) and rejected steps."""
    w = y[10:13]
    l_body = inertia * w
    energy = 0.5 * fixed_order.dot(w, l_body)
    carried_l = fixed_order.norm(y[14:17])
    nan = math.nan
    return {"energy_drift": energy / y[13] - 1.0 if y[13] > 0.0 else nan,
            "angular_momentum_drift": (fixed_order.norm(l_body) / carried_l - 1.0
                                       if carried_l > 0.0 else nan),
            "rotations": float(counters[0]), "rejected_steps": int(counters[1])}


def _fly(y, params, settings, outer, atol, rtol, sample_interval, on_sample, counters,
         averaged):
    """Integrate a lifted-off flight in segments; returns (t, steps, outcome).

    With method "splitting", DOP853 flies up to splitting_radius Rc (its
    outer-radius stop locates the switch point), the splitting integrator
    from there on; "averaging" as "splitting", with averaged stretches
    beyond averaging_radius (`AveragingLeg`; `averaged` receives its
    account); with "rk4" step-doubling RK4 flies all the way (`counters`
    accumulates its rotations and rejected steps). Each compiled call makes
    at most CHUNK_STEPS steps and
    the next one goes on from exactly where it stopped (the step size, the
    cached derivative or table values carry over), so the chunking never
    changes the trajectory; between calls Python sees signals (Ctrl-C stops
    a serial campaign within a chunk, not after a 1 mm flight of minutes)
    and other threads get the GIL.
    """
    t, steps = 0.0, 0
    h, lifted = settings.initial_step, False
    interval = sample_interval if on_sample is not None and sample_interval else math.inf
    derivative = np.empty(dynamics.STATE_SIZE)
    cache = np.empty(splitting.CACHE_SIZE)
    switch, near = math.inf, 0.0
    if settings.method in ("splitting", "averaging"):
        switch = max(settings.splitting_radius * params.nucleus_radius, params.nucleus_radius)
        if settings.surface_steps_per_rotation > 0.0:
            # splitting from the surface, with its own step count inside the switch
            switch, near = params.nucleus_radius, switch
    split, split_fresh = switch <= params.nucleus_radius, True
    averaging = AveragingLeg(settings, params)
    next_sample, outcome = interval, None
    while outcome is None:
        # samples are taken at the first step at or after each sample time
        # (soft stop), so sampling never changes the trajectory; the time
        # limit is a hard stop
        soft = next_sample < settings.max_time
        t_stop = next_sample if soft else settings.max_time
        step_limit = min(settings.max_steps, steps + CHUNK_STEPS)
        if settings.method == "rk4":
            status, t, h, steps, lifted = step_doubling.rk4_segment(
                y, derivative, steps == 0, t, h, t_stop, soft, steps, step_limit, outer,
                lifted, rtol, settings.local_extrapolation, counters, params)
        elif split and (leg := averaging.fly(y, t, t_stop, soft, steps, step_limit,
                                              outer)) is not None:
            (status, t, steps), split_fresh = leg, True
        elif split:
            stop, soft_stop = averaging.stop_for_splitting(t, t_stop, soft)
            # inside splitting_radius (flown from the surface) the segment stops on
            # it, where the steps per rotation change, as the DOP853 leg does; and
            # on averaging_radius, where the averaging's first try is made
            boundary = averaging.boundary(y, boundary_inside(y, near, outer))
            status, t, steps, lifted = splitting.split_segment(
                y, cache, split_fresh, t, stop, soft_stop, steps, step_limit, boundary,
                lifted, float(settings.steps_per_rotation), near,
                float(settings.surface_steps_per_rotation), params)
            split_fresh = False
            if status == dynamics.REACHED_OUTER and boundary < outer:
                status = dynamics.SEGMENT_END       # on a radius inside: go on from there
        else:
            status, t, h, steps, lifted = dynamics.integrate_segment(
                y, derivative, steps == 0, t, h, t_stop, soft, steps, step_limit,
                min(outer, switch), lifted, atol, rtol,
                dynamics.RK_A, dynamics.RK_B, dynamics.RK_C, dynamics.RK_E3, dynamics.RK_E5,
                params)
            if status == dynamics.REACHED_OUTER and switch < outer:
                split, status, lifted = True, dynamics.SEGMENT_END, True
        if status == dynamics.STEP_LIMIT and steps < settings.max_steps:
            continue                  # a chunk ended: go on from the same state
        while next_sample <= t:
            next_sample += interval
        outcome = _outcome(status, t, settings)
        if outcome is None and on_sample is not None and t >= t_stop:
            on_sample(_sample(t, y, params))
    if on_sample is not None:
        on_sample(_sample(t, y, params))
    averaged.update(averaging.diagnostics())
    return t, steps, outcome


def final_state(body: Body, comet: Comet, gas_model: GasModel, interaction: str,
                release: Release, shadowing: bool, settings: IntegratorSettings,
                y: np.ndarray, t: float, steps: int, outcome: Outcome, meteoroid_id: int,
                seed: int, wall_time: float) -> FinalState:
    """Analyse the state at the end of a flight (physics spec section 7)."""
    position, velocity = y[0:3], y[3:6]
    attitude = np.array([y[7], y[8], y[9], y[6]])
    w = y[10:13]
    z = fixed_order.norm(position)
    nan = math.nan
    flown = outcome not in (Outcome.NO_LIFTOFF,)
    if flown and np.all(np.isfinite(y)):
        spin = spin_state(body.inertia, w, attitude, position / z, settings.principal_tolerance)
        speed = fixed_order.norm(velocity)
        translational = 0.5 * body.mass * speed * speed
        derived = dict(
            ejection_velocity=speed,
            spin_frequency=spin.spin_frequency,
            angular_momentum_x=float(spin.angular_momentum[0]),
            angular_momentum_y=float(spin.angular_momentum[1]),
            angular_momentum_z=float(spin.angular_momentum[2]),
            l_flow_angle=spin.l_flow_angle,
            rotational_energy=spin.rotational_energy,
            dynamic_inertia=spin.dynamic_inertia,
            rotation_mode=spin.mode.value,
            tumbling_angle=spin.tumbling_angle,
            energy_ratio=spin.rotational_energy / translational if translational > 0 else nan,
            tensile_stress=(math.pi ** 2 / 2.0) * body.density * body.size ** 2
            * spin.spin_frequency ** 2,
        )
    else:
        derived = dict(
            ejection_velocity=nan, spin_frequency=nan, angular_momentum_x=nan,
            angular_momentum_y=nan, angular_momentum_z=nan, l_flow_angle=nan,
            rotational_energy=nan, dynamic_inertia=nan, rotation_mode=RotationMode.NONE.value,
            tumbling_angle=nan, energy_ratio=nan, tensile_stress=nan)
    return FinalState(
        meteoroid_id=int(meteoroid_id), seed=int(seed), shape_set=body.shape_set,
        shape_name=body.name, shape_hash=body.content_hash, size=body.size,
        density=body.density, mass=body.mass, inertia_1=float(body.inertia[0]),
        inertia_2=float(body.inertia[1]), inertia_3=float(body.inertia[2]),
        gas_model=gas_model.name, interaction=interaction, shadowing=bool(shadowing),
        release_r_au=float(release.r_au), release_true_anomaly=float(release.true_anomaly),
        outcome=outcome.value, steps=int(steps), wall_time=float(wall_time),
        flight_time=float(t), final_z=z,
        position_x=float(position[0]), position_y=float(position[1]),
        position_z=float(position[2]),
        velocity_x=float(velocity[0]), velocity_y=float(velocity[1]),
        velocity_z=float(velocity[2]),
        attitude_x=float(attitude[0]), attitude_y=float(attitude[1]),
        attitude_z=float(attitude[2]), attitude_w=float(attitude[3]),
        angular_velocity_x=float(w[0]), angular_velocity_y=float(w[1]),
        angular_velocity_z=float(w[2]),
        **derived,
    )
