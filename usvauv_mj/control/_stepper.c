/* Physics steps for the native control step (usvauv_mj/control/native_step.py).
 *
 * stepper_step(m, d, k, msg, msg_len) calls MuJoCo's mj_step k times, the way the Python
 * bindings' mujoco.mj_step does (python/mujoco/errors.h of MuJoCo 4.0.1, InterceptMjErrors):
 * a thread-local log handler is installed for the duration, so that a MuJoCo error
 * (mju_error: an invalid integrator, an arena overflow) longjmps back here and is returned
 * as an error code with its message, instead of reaching MuJoCo's default handler, which
 * prints and ends the process. Warnings and other messages are forwarded, as the bindings
 * do, to the previous thread-local handler or else to the global one.
 *
 * stepper_check(m, d, max_speed) is the test of usvauv_mj.sim.check_state without its message:
 * 0 where check_state passes, 1 where it raises (a fatal warning was counted, qpos or qvel is
 * not finite, or some |qvel| exceeds max_speed); Python calls check_state for the message.
 *
 * Nothing is linked: the addresses of mj_step and of MuJoCo's two (exported, private)
 * log-handler accessors are handed in by stepper_init, read by ctypes from the libmujoco
 * that the mujoco Python package loaded. It must be that very library: mjcb_passive and
 * mjcb_act_dyn, which carry the hydrodynamics and the thruster dynamics, are its globals.
 */
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>
#include <mujoco/mjtype.h>

typedef void (*step_fn)(const mjModel*, mjData*);
typedef mjfLogHandler (*set_tls_fn)(mjfLogHandler);
typedef mjfLogHandler (*get_global_fn)(void);

static step_fn g_step = NULL;
static set_tls_fn g_set_tls = NULL;
static get_global_fn g_get_global = NULL;

static _Thread_local jmp_buf t_jmp;
static _Thread_local mjfLogHandler t_forward = NULL;
static _Thread_local char t_msg[1200];

/* 1: the three addresses are set (none may be NULL). */
int stepper_init(void* step, void* set_tls, void* get_global) {
  if (!step || !set_tls || !get_global) return 0;
  g_step = (step_fn)step;
  g_set_tls = (set_tls_fn)set_tls;
  g_get_global = (get_global_fn)get_global;
  return 1;
}

static void on_log(const mjLogMessage* msg) {
  if (msg->level != mjLOG_ERROR) {
    if (t_forward) t_forward(msg);
    return;
  }
  if (msg->func) {
    snprintf(t_msg, sizeof(t_msg), "%s: %s", msg->func, msg->subject);
  } else {
    snprintf(t_msg, sizeof(t_msg), "%s", msg->subject);
  }
  longjmp(t_jmp, 1);
}

/* k calls of mj_step(m, d). Returns 0, 1 after a MuJoCo error (its message, NUL-terminated
 * and cut to msg_len - 1 bytes, is in msg; the steps before it stand), or 2 if
 * stepper_init has not run. */
int stepper_step(const mjModel* m, mjData* d, int k, char* msg, int msg_len) {
  if (!g_step) return 2;
  mjfLogHandler prev = g_set_tls(on_log);
  mjfLogHandler old_forward = t_forward;
  t_forward = prev ? prev : g_get_global();
  /* nothing that changes between setjmp and longjmp is read after the jump */
  if (setjmp(t_jmp) == 0) {
    for (int i = 0; i < k; i++) g_step(m, d);
    t_forward = old_forward;
    g_set_tls(prev);
    return 0;
  }
  t_forward = old_forward;
  g_set_tls(prev);
  if (msg && msg_len > 0) {
    strncpy(msg, t_msg, (size_t)msg_len - 1);
    msg[msg_len - 1] = '\0';
  }
  return 1;
}

/* 0: the state passes usvauv_mj.sim.check_state(m, d, max_speed); 1: it does not. */
int stepper_check(const mjModel* m, const mjData* d, double max_speed) {
  static const int fatal[] = {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC, mjWARN_BADCTRL};
  for (int i = 0; i < 4; i++) {
    if (d->warning[fatal[i]].number) return 1;
  }
  for (int i = 0; i < m->nq; i++) {
    if (!isfinite(d->qpos[i])) return 1;
  }
  for (int i = 0; i < m->nv; i++) {
    if (!isfinite(d->qvel[i])) return 1;
  }
  for (int i = 0; i < m->nv; i++) {
    if (fabs(d->qvel[i]) > max_speed) return 1;
  }
  return 0;
}
