/* Native actuator dynamics for usvauv-mj: MuJoCo's mjcb_act_dyn and mjcb_act_gain.
 *
 * Both callbacks are pure functions of (m, d): every number they need lives in the model
 * (actuator_dynprm / actuator_gainprm), so there is no registry and no state. They act only
 * on actuators that carry this file's tag in the last parameter slot; any other user-type
 * actuator is handed to the callback that was installed before (or left alone).
 *
 * T200 thrust response (dyntype="user", actdim=3): von Benzon et al. 2022, J. Mar. Sci. Eng.
 * 10(12):1898, eq. 19, K(s) = (6136 s + 108700) / (s^3 + 89 s^2 + 9258 s + 108700), from the
 * commanded to the produced thrust. It is discretised by zero-order hold at the physics step
 * (exact for a piecewise-constant ctrl) into H(z) = (b1 z^2 + b2 z + b3) /
 * (z^3 + a1 z^2 + a2 z + a3) and realised in observable canonical form with the output last
 * (MuJoCo's force uses the last activation): with x = act[0..2], u = ctrl (clamped),
 *   x0' = -a3 x2 + b3 u,   x1' = x0 - a2 x2 + b2 u,   x2' = x1 - a1 x2 + b1 u,   y = x2.
 * MuJoCo integrates act with Euler, so act_dot = (x' - x) / dt lands exactly on x'.
 * dynprm = [b1, b2, b3, a1, a2, a3, dt, 0, 0, TAG]; dt must equal m->opt.timestep, else the
 * activation derivative is NaN (the Python side rewrites the coefficients for the model's
 * timestep before stepping: usvauv_mj/control/actuator_dynamics.py).
 *
 * Propeller thrust k n|n| (gaintype="user" on a filterexact shaft-speed state, act = n):
 * Fossen's Otter (PythonVehicleSimulator otter.py): thrust = k_pos n|n| for n > 0, k_neg n|n|
 * otherwise. MuJoCo multiplies the gain by act, so gain = k |n|.
 * gainprm = [k_pos, k_neg, 0, ..., TAG].
 */
#include <math.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#define TAG 19022.0 /* marks actuators these callbacks own (issue 19, eq. 19 of a 2022 paper) */

typedef mjtNum (*act_fn)(const mjModel*, const mjData*, int);
static act_fn g_prev_dyn = NULL;
static act_fn g_prev_gain = NULL;

void actuators_set_previous(act_fn dyn, act_fn gain) {
  g_prev_dyn = dyn;
  g_prev_gain = gain;
}

double actuators_tag(void) { return TAG; }

mjtNum actuators_dyn(const mjModel* m, const mjData* d, int id) {
  const mjtNum* p = m->actuator_dynprm + id * mjNDYN;
  if (p[mjNDYN - 1] != TAG || m->actuator_actnum[id] != 3) {
    return g_prev_dyn ? g_prev_dyn(m, d, id) : 0;
  }
  int adr = m->actuator_actadr[id];
  const mjtNum* x = d->act + adr;
  mjtNum* xd = d->act_dot + adr;
  const mjtNum dt = m->opt.timestep;
  if (p[6] != dt) {
    xd[0] = xd[1] = xd[2] = NAN;
    return 0;
  }
  mjtNum u = d->ctrl[id];
  if (m->actuator_ctrllimited[id]) {
    const mjtNum* r = m->actuator_ctrlrange + 2 * id;
    u = u < r[0] ? r[0] : (u > r[1] ? r[1] : u);
  }
  const mjtNum x0n = -p[5] * x[2] + p[2] * u;
  const mjtNum x1n = x[0] - p[4] * x[2] + p[1] * u;
  const mjtNum x2n = x[1] - p[3] * x[2] + p[0] * u;
  xd[0] = (x0n - x[0]) / dt;
  xd[1] = (x1n - x[1]) / dt;
  xd[2] = (x2n - x[2]) / dt;
  return 0;
}

mjtNum actuators_gain(const mjModel* m, const mjData* d, int id) {
  const mjtNum* p = m->actuator_gainprm + id * mjNGAIN;
  if (p[mjNGAIN - 1] != TAG || m->actuator_actnum[id] != 1) {
    return g_prev_gain ? g_prev_gain(m, d, id) : 0;
  }
  const mjtNum n = d->act[m->actuator_actadr[id]];
  return n > 0 ? p[0] * n : -p[1] * n;
}
