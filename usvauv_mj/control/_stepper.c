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
 * MuJoCo's profiling timers are off for the duration of a stepper_step: its TM_START / TM_END
 * read the clock through the global mjcb_time whenever it is set, and the Python bindings
 * always set it (to a wall-clock timer), so each physics step reads the clock many times
 * (7 % of an mj_step of this scene, measured) for mjData.timer, which nothing here reads. With
 * mjcb_time NULL the timers are skipped (they read 0); nothing else of the step depends on
 * them, so the state comes out bit for bit the same. The first stepper_step in flight saves
 * mjcb_time and clears it, the last one out restores it (a counter under a mutex, so that
 * concurrent steps in several threads leave it as they found it), unless someone set it
 * meanwhile; a process forked meanwhile starts with the timer restored (pthread_atfork). The
 * cost: mjData.timer does not count the native steps, and a mujoco.mj_step in another thread
 * while a native step runs records garbage timings (never physics).
 *
 * Nothing is linked: the addresses of mj_step, of MuJoCo's two (exported, private)
 * log-handler accessors and of the mjcb_time global are handed in by stepper_init, read by
 * ctypes from the libmujoco that the mujoco Python package loaded. It must be that very
 * library: mjcb_passive and mjcb_act_dyn, which carry the hydrodynamics and the thruster
 * dynamics, are its globals.
 */
#include <math.h>
#include <pthread.h>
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
static mjfTime* g_time = NULL; /* &mjcb_time */
static pthread_mutex_t g_time_lock = PTHREAD_MUTEX_INITIALIZER;
static int g_time_users = 0;   /* stepper_step calls in flight (all threads) */
static mjfTime g_time_saved = NULL;

static _Thread_local jmp_buf t_jmp;
static _Thread_local mjfLogHandler t_forward = NULL;
static _Thread_local char t_msg[1200];

/* fork: the lock is held across it (no child copies a half-changed count), and the child,
 * which has none of the parent's other threads, starts with no step in flight and the
 * timer as it was before the steps that were in flight in the parent. */
static void fork_prepare(void) { pthread_mutex_lock(&g_time_lock); }
static void fork_parent(void) { pthread_mutex_unlock(&g_time_lock); }
static void fork_child(void) {
  if (g_time_users > 0 && g_time && *g_time == NULL) *g_time = g_time_saved;
  g_time_users = 0;
  pthread_mutex_init(&g_time_lock, NULL);
}

/* 1: the four addresses are set (none may be NULL). */
int stepper_init(void* step, void* set_tls, void* get_global, void* time_global) {
  static int fork_handlers = 0;
  if (!step || !set_tls || !get_global || !time_global) return 0;
  g_step = (step_fn)step;
  g_set_tls = (set_tls_fn)set_tls;
  g_get_global = (get_global_fn)get_global;
  g_time = (mjfTime*)time_global;
  if (!fork_handlers && pthread_atfork(fork_prepare, fork_parent, fork_child) == 0) {
    fork_handlers = 1;
  }
  return 1;
}

/* MuJoCo's timers off while any stepper_step runs (see the top of the file). */
static void timers_off(void) {
  pthread_mutex_lock(&g_time_lock);
  if (g_time_users++ == 0) {
    g_time_saved = *g_time;
    *g_time = NULL;
  }
  pthread_mutex_unlock(&g_time_lock);
}

static void timers_back(void) {
  pthread_mutex_lock(&g_time_lock);
  if (--g_time_users == 0 && *g_time == NULL) *g_time = g_time_saved;
  pthread_mutex_unlock(&g_time_lock);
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
  timers_off();
  /* nothing that changes between setjmp and longjmp is read after the jump */
  if (setjmp(t_jmp) == 0) {
    for (int i = 0; i < k; i++) g_step(m, d);
    timers_back();
    t_forward = old_forward;
    g_set_tls(prev);
    return 0;
  }
  timers_back();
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
