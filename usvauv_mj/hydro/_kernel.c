/* Native hydrodynamics kernel for usvauv-mj, called through MuJoCo's mjcb_passive.
 *
 * Equations (Fossen 2021, "Handbook of Marine Craft Hydrodynamics and Motion Control", 2nd ed.):
 *   restoring:   buoyancy rho*g*V_sub acting up at the centre of buoyancy (eq. 4.6); gravity
 *                stays with MuJoCo;
 *   damping:     tau_D = -(D_l + D_q |nu_r|) nu_r on the body-frame velocity relative to the
 *                water, nu_r = [R^T (v - v_c); omega] (eqs. 6.61, 10.24);
 *   added mass:  -M_A nu_r_dot - C_A(nu_r) nu_r with diagonal M_A (eqs. 6.42-6.46); the bulk of
 *                M_A sits in MuJoCo's dof_armature (implicit, unconditionally stable), the small
 *                anisotropic remainder uses the previous step's acceleration;
 *   fluid inertia (Morison / Froude-Krylov): (rho*V + M_A) Du_c/Dt for a current that
 *                accelerates in time or space, Du_c/Dt from the analytic gradients of the
 *                grid interpolant and of the vortices.
 * The surface hull floats on eta(x, y, t): its buoyancy is summed over vertical columns, each
 * submerged to the local surface, so it heaves, rolls and pitches with the waves. A column's
 * section a(h) = a_w sum c_i (h/T)^i up to T and a_w above; its buoyancy acts at the centroid
 * of its submerged part, on the column's body-fixed axis. The hull adds the cross-flow drag of
 * Fossen (2021) eq. 6.114 (strip theory, sway and yaw): Y = -1/2 rho T C_d int |v + x r|
 * (v + x r) dx, N = -1/2 rho T C_d int x |v + x r| (v + x r) dx over the length, summed
 * over stations as Fossen's gnc.py crossFlowDrag does (see body_forces).
 *
 * The NumPy twin of every line below is usvauv_mj/hydro/reference.py; keep both identical.
 * Frames: MuJoCo world z-up, body x-forward/y-left/z-up (FLU). Diagonal M_A, D_l, D_q are the
 * same in Fossen's FRD frame (the FRD->FLU map is a rotation by pi about x).
 *
 * The callback is a pure function of (m, d): it reads state and adds to qfrc_passive.
 */
#include <math.h>
#include <stddef.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

/* Keep in the same order as usvauv_mj/hydro/ocean.py:_COcean. */
typedef struct {
  double current[3];
  double eta_mean;
  int grid_nx, grid_ny;
  double grid_x0, grid_y0, grid_dx, grid_dy, grid_t0, grid_t1;
  const double *grid_u0, *grid_v0, *grid_eta0, *grid_u1, *grid_v1, *grid_eta1;
  int n_vortex;
  const double* vortex; /* n x 6: x0, y0, vx, vy, gamma, delta */
  double vortex_t_ref;
  double vortex_decay_depth; /* 0 = depth-uniform */
  double water_depth;
  int n_wave;
  const double* wave; /* n x 7: a, kx, ky, omega, phase, k, exp(-2kh) (wind sea, Airy) */
  double eta_bound;   /* an upper bound of eta over the interval: deeper bodies skip eta */
} OceanState;

/* Keep in the same order as usvauv_mj/hydro/native.py:_CBody. */
typedef struct {
  int body_id;
  int qpos_adr, dof_adr;     /* free joint addresses */
  int kind;                  /* 0: submerged rigid body, 1: surface hull */
  double volume;             /* displaced volume when fully submerged (m^3) */
  double height;             /* vertical extent used for partial submergence (m) */
  double r_cob[3];           /* centre of buoyancy, body frame (m) */
  double added_mass[6];      /* diag(X_udot .. N_rdot) as positive numbers (kg, kg m^2) */
  double armature[6];        /* the part of added_mass put into dof_armature (world trans, body rot) */
  double lin_damp[6];        /* (N s/m, N m s/rad) */
  double quad_damp[6];       /* (N s^2/m^2, N m s^2/rad^2) */
  int n_cols;                /* hull: number of buoyancy columns */
  const double* cols;        /* hull: n_cols x 3 body-frame column keels (m) */
  const double* col_area;    /* hull: n_cols waterline areas (m^2) */
  const double* col_sec;     /* hull: n_cols x 10: a_w T c_i / (i + 1), a_w T^2 c_i / (i + 2),
                                i = 0..4, from a(h)/a_w = sum c_i (h/T)^i (volume, moment) */
  double sec_height;         /* hull: height T of the section polynomial (m) */
  double col_height;         /* hull: column height (m) */
  double design_volume;      /* hull: displaced volume at the design draft (m^3) */
  int cf_strips;             /* hull: strips of the cross-flow integral (0 = none) */
  double cf_length;          /* hull: length of the cross-flow integral (m) */
  double cf_draft_cd;        /* hull: draft x 2-D drag coefficient (m) */
} HydroBody;

typedef struct {
  double rho;   /* water density (kg/m^3) */
  int n_bodies;
  const HydroBody* bodies;
  const OceanState* ocean;
} HydroModel;

/* The small helpers are always inlined (GCC at -O2 kept bilinear and ocean_eta as calls, ~10 %
 * of the kernel's own time): the same operations in the same order, so the same bits. */
#if defined(__GNUC__) || defined(__clang__)
#define HELPER static inline __attribute__((always_inline))
#else
#define HELPER static inline
#endif

#define MAX_MODELS 256
static const mjModel* g_models[MAX_MODELS];
static const HydroModel* g_params[MAX_MODELS];
typedef void (*passive_fn)(const mjModel*, mjData*);
static passive_fn g_previous = NULL;

int hydro_register(const mjModel* m, const HydroModel* hm) {
  for (int i = 0; i < MAX_MODELS; i++) {
    if (g_models[i] == m) { g_params[i] = hm; return i; }
  }
  for (int i = 0; i < MAX_MODELS; i++) {
    if (g_models[i] == NULL) { g_models[i] = m; g_params[i] = hm; return i; }
  }
  return -1;
}

int hydro_unregister(const mjModel* m) {
  for (int i = 0; i < MAX_MODELS; i++) {
    if (g_models[i] == m) { g_models[i] = NULL; g_params[i] = NULL; return 0; }
  }
  return -1;
}

int hydro_count(void) {
  int n = 0;
  for (int i = 0; i < MAX_MODELS; i++) n += g_models[i] != NULL;
  return n;
}

void hydro_set_previous(passive_fn f) { g_previous = f; }

/* ---- ocean sampling (twin: OceanSnapshot.sample / eta_rate) ------------------------------ */
HELPER double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

HELPER double bilinear(const double* a, int nx, int i, int j, double fx, double fy) {
  return a[j * nx + i] * (1 - fx) * (1 - fy) + a[j * nx + i + 1] * fx * (1 - fy) +
         a[(j + 1) * nx + i] * (1 - fx) * fy + a[(j + 1) * nx + i + 1] * fx * fy;
}

/* What the kernel needs of the water at one point: velocity (world), surface elevation, its
 * rate, and the horizontal velocity gradient and time derivative for the fluid acceleration. */
typedef struct {
  double vel[3];
  double eta, eta_rate;
  double dudx, dudy, dvdx, dvdy, dudt, dvdt, dwdt;
} Water;

/* Wind-sea elevation (twin: ocean.py, OceanSnapshot.water). */
HELPER double waves_eta(const OceanState* o, double x, double y, double t) {
  double e = 0.0;
  for (int i = 0; i < o->n_wave; i++) {
    const double* c = o->wave + 7 * i;
    e += c[0] * cos(c[1] * x + c[2] * y - c[3] * t + c[4]);
  }
  return e;
}

/* Airy orbital velocity, its gradient and local acceleration, at z clamped to <= 0. */
static void waves_add(const OceanState* o, double x, double y, double z, double t, Water* w) {
  double ze = z < 0 ? z : 0.0, h = o->water_depth;
  for (int i = 0; i < o->n_wave; i++) {
    const double* c = o->wave + 7 * i;
    double a = c[0], kx = c[1], ky = c[2], om = c[3], k = c[5];
    double th = kx * x + ky * y - om * t + c[4], ct = cos(th), st = sin(th);
    double ep = exp(k * ze), em = exp(-k * (ze + 2.0 * h)), den = 1.0 - c[6];
    double C = (ep + em) / den, S = (ep - em) / den;
    double khx = kx / k, khy = ky / k, aoc = a * om * C;
    w->eta += a * ct;
    w->vel[0] += aoc * ct * khx;
    w->vel[1] += aoc * ct * khy;
    w->vel[2] += a * om * S * st;
    w->dudx -= aoc * st * kx * khx;
    w->dudy -= aoc * st * ky * khx;
    w->dvdx -= aoc * st * kx * khy;
    w->dvdy -= aoc * st * ky * khy;
    w->dudt += aoc * om * st * khx;
    w->dvdt += aoc * om * st * khy;
    w->dwdt -= a * om * om * S * ct;
  }
}

/* Vortex kernel g(R) = (1 - exp(-R/d2)) / R and its derivative g'(R), R = r^2, with the
 * series near the core where the closed forms cancel (twin: ocean.py:_vortex_g). */
HELPER void vortex_g(double R, double d2, double* g, double* gp) {
  double q = R / d2;
  if (q < 1e-4) {
    *g = (1.0 - 0.5 * q + q * q / 6.0) / d2;
    *gp = (-0.5 + q / 3.0 - q * q / 8.0) / (d2 * d2);
  } else {
    double one_m_e = -expm1(-q), e = 1.0 - one_m_e;
    *g = one_m_e / R;
    *gp = (q * e - one_m_e) / (R * R);
  }
}

/* Grid-only surface elevation (the hull columns need nothing else). */
HELPER double ocean_eta(const OceanState* o, double x, double y, double t) {
  double ew = o->n_wave > 0 ? waves_eta(o, x, y, t) : 0.0;
  if (!o->grid_u0) return o->eta_mean + ew;
  int nx = o->grid_nx, ny = o->grid_ny;
  double gx = clampd((x - o->grid_x0) / o->grid_dx, 0.0, nx - 1.0);
  double gy = clampd((y - o->grid_y0) / o->grid_dy, 0.0, ny - 1.0);
  int i = (int)floor(gx), j = (int)floor(gy);
  if (i > nx - 2) i = nx - 2;
  if (j > ny - 2) j = ny - 2;
  double fx = gx - i, fy = gy - j;
  double s = clampd((t - o->grid_t0) / (o->grid_t1 - o->grid_t0), 0.0, 1.0);
  return o->eta_mean + (1 - s) * bilinear(o->grid_eta0, nx, i, j, fx, fy) +
         s * bilinear(o->grid_eta1, nx, i, j, fx, fy) + ew;
}

/* d/dx, d/dy of the bilinear interpolant in cell (i, j) (per grid unit). */
HELPER void bilinear_grad(const double* a, int nx, int i, int j, double fx, double fy,
                          double* ax, double* ay) {
  double a00 = a[j * nx + i], a10 = a[j * nx + i + 1];
  double a01 = a[(j + 1) * nx + i], a11 = a[(j + 1) * nx + i + 1];
  *ax = (a10 - a00) * (1 - fy) + (a11 - a01) * fy;
  *ay = (a01 - a00) * (1 - fx) + (a11 - a10) * fx;
}

/* Water at (x, y, z, t) (twin: OceanSnapshot.water). */
static void ocean_sample(const OceanState* o, double x, double y, double z, double t, Water* w) {
  w->vel[0] = o->current[0]; w->vel[1] = o->current[1]; w->vel[2] = o->current[2];
  w->eta = o->eta_mean;
  w->eta_rate = 0.0;
  w->dudx = w->dudy = w->dvdx = w->dvdy = w->dudt = w->dvdt = w->dwdt = 0.0;
  if (o->grid_u0) {
    int nx = o->grid_nx, ny = o->grid_ny;
    double rx = (x - o->grid_x0) / o->grid_dx, ry = (y - o->grid_y0) / o->grid_dy;
    double gx = clampd(rx, 0.0, nx - 1.0), gy = clampd(ry, 0.0, ny - 1.0);
    int i = (int)floor(gx), j = (int)floor(gy);
    if (i > nx - 2) i = nx - 2;
    if (j > ny - 2) j = ny - 2;
    double fx = gx - i, fy = gy - j;
    double span = o->grid_t1 - o->grid_t0;
    double s = clampd((t - o->grid_t0) / span, 0.0, 1.0);
    double in_t = (t >= o->grid_t0 && t <= o->grid_t1) ? 1.0 / span : 0.0;
    double in_x = (rx >= 0.0 && rx <= nx - 1.0) ? 1.0 / o->grid_dx : 0.0;
    double in_y = (ry >= 0.0 && ry <= ny - 1.0) ? 1.0 / o->grid_dy : 0.0;
    double u0 = bilinear(o->grid_u0, nx, i, j, fx, fy), u1 = bilinear(o->grid_u1, nx, i, j, fx, fy);
    double v0 = bilinear(o->grid_v0, nx, i, j, fx, fy), v1 = bilinear(o->grid_v1, nx, i, j, fx, fy);
    double e0 = bilinear(o->grid_eta0, nx, i, j, fx, fy), e1 = bilinear(o->grid_eta1, nx, i, j, fx, fy);
    w->vel[0] += (1 - s) * u0 + s * u1;
    w->vel[1] += (1 - s) * v0 + s * v1;
    w->eta += (1 - s) * e0 + s * e1;
    w->eta_rate = (e1 - e0) * in_t;
    w->dudt = (u1 - u0) * in_t;
    w->dvdt = (v1 - v0) * in_t;
    double ax0, ay0, ax1, ay1;
    bilinear_grad(o->grid_u0, nx, i, j, fx, fy, &ax0, &ay0);
    bilinear_grad(o->grid_u1, nx, i, j, fx, fy, &ax1, &ay1);
    w->dudx = ((1 - s) * ax0 + s * ax1) * in_x;
    w->dudy = ((1 - s) * ay0 + s * ay1) * in_y;
    bilinear_grad(o->grid_v0, nx, i, j, fx, fy, &ax0, &ay0);
    bilinear_grad(o->grid_v1, nx, i, j, fx, fy, &ax1, &ay1);
    w->dvdx = ((1 - s) * ax0 + s * ax1) * in_x;
    w->dvdy = ((1 - s) * ay0 + s * ay1) * in_y;
  }
  if (o->n_vortex > 0) {
    double decay = 1.0;
    if (o->vortex_decay_depth > 0) decay = exp((z < 0 ? z : 0.0) / o->vortex_decay_depth);
    double dt = t - o->vortex_t_ref;
    for (int k = 0; k < o->n_vortex; k++) {
      const double* p = o->vortex + 6 * k;
      double rx = x - (p[0] + p[2] * dt), ry = y - (p[1] + p[3] * dt);
      double g, gp;
      vortex_g(rx * rx + ry * ry, p[5] * p[5], &g, &gp);
      double K = p[4] / (2.0 * M_PI) * decay;
      double uxx = -K * gp * 2 * rx * ry, uxy = -K * (g + gp * 2 * ry * ry);
      double vyx = K * (g + gp * 2 * rx * rx), vyy = K * gp * 2 * rx * ry;
      w->vel[0] += -K * g * ry;
      w->vel[1] += K * g * rx;
      w->dudx += uxx; w->dudy += uxy; w->dvdx += vyx; w->dvdy += vyy;
      /* the centre drifts at (vx, vy): d/dt u(x - c(t)) = -grad u . c' */
      w->dudt -= uxx * p[2] + uxy * p[3];
      w->dvdt -= vyx * p[2] + vyy * p[3];
    }
  }
  /* Shallow-water vertical velocity: linear from 0 at the bed to d(eta)/dt at the surface. */
  if (o->water_depth > 0 && w->eta_rate != 0.0) {
    w->vel[2] += w->eta_rate * clampd((z + o->water_depth) / (o->water_depth + w->eta), 0.0, 1.0);
  }
  if (o->n_wave > 0) waves_add(o, x, y, z, t, w);
}

/* Material derivative Du/Dt = du/dt + (u . grad) u of the horizontal current (world), plus the
 * wind sea's local vertical acceleration. */
HELPER void fluid_accel(const Water* w, double a[3]) {
  a[0] = w->dudt + w->vel[0] * w->dudx + w->vel[1] * w->dudy;
  a[1] = w->dvdt + w->vel[0] * w->dvdx + w->vel[1] * w->dvdy;
  a[2] = w->dwdt;
}

/* ---- small linear algebra (R row-major, world_from_body) --------------------------------- */
HELPER void mat_vec(const double R[9], const double v[3], double r[3]) {
  for (int i = 0; i < 3; i++) r[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
}
HELPER void mat_t_vec(const double R[9], const double v[3], double r[3]) {
  for (int i = 0; i < 3; i++) r[i] = R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2];
}
HELPER void cross(const double a[3], const double b[3], double r[3]) {
  r[0] = a[1] * b[2] - a[2] * b[1];
  r[1] = a[2] * b[0] - a[0] * b[2];
  r[2] = a[0] * b[1] - a[1] * b[0];
}

/* Adds a world force F at world point P (and a world torque M) to a free body's generalised
 * forces: translational dofs take F, rotational dofs (body frame) take R^T (M + (P - p) x F). */
HELPER void add_wrench(double* qfrc, const double R[9], const double p[3], const double F[3],
                       const double M[3], const double P[3]) {
  double arm[3] = {P[0] - p[0], P[1] - p[1], P[2] - p[2]}, tq[3], tb[3];
  cross(arm, F, tq);
  tq[0] += M[0]; tq[1] += M[1]; tq[2] += M[2];
  mat_t_vec(R, tq, tb);
  qfrc[0] += F[0]; qfrc[1] += F[1]; qfrc[2] += F[2];
  qfrc[3] += tb[0]; qfrc[4] += tb[1]; qfrc[5] += tb[2];
}

static void body_forces(const mjModel* m, mjData* d, const HydroModel* hm, const HydroBody* b) {
  const OceanState* o = hm->ocean;
  const double rho = hm->rho, g = -m->opt.gravity[2];
  const double* p = d->xpos + 3 * b->body_id;
  const double* R = d->xmat + 9 * b->body_id;
  const double* qv = d->qvel + b->dof_adr;
  const double* qa = d->qacc_warmstart + b->dof_adr; /* previous step: pure in (m, d) */
  double* qf = d->qfrc_passive + b->dof_adr;
  const double t = d->time;
  const double zero[3] = {0, 0, 0};

  Water wat;
  ocean_sample(o, p[0], p[1], p[2], t, &wat);
  const double* uc = wat.vel;

  /* Submerged volume and the scale of all fluid forces. */
  double frac;
  if (b->kind == 0) {
    double cob[3];
    mat_vec(R, b->r_cob, cob);
    double zc = p[2] + cob[2];
    double P[3] = {p[0] + cob[0], p[1] + cob[1], zc};
    /* fully submerged whenever the top is below any possible surface: skip the lookup */
    double top = zc + 0.5 * b->height;
    double eta_c = top < o->eta_bound ? o->eta_bound : ocean_eta(o, P[0], P[1], t);
    frac = clampd((eta_c - (zc - 0.5 * b->height)) / b->height, 0.0, 1.0);
    double Fb[3] = {0, 0, rho * g * b->volume * frac};
    add_wrench(qf, R, p, Fb, zero, P);
  } else {
    /* Column k: submerged volume v and its first moment q about the keel; the vertical force
     * rho g v acts at c + (q / v) z_body, so its moment about the origin is
     * rho g (c_y v + q z_y, -(c_x v + q z_x), 0) (world; no division needed). */
    double vsub = 0.0, mx = 0.0, my = 0.0;
    const double T = b->sec_height, invT = 1.0 / T;
    const double ax = R[2], ay = R[5]; /* x, y of the body z axis in the world */
    for (int k = 0; k < b->n_cols; k++) {
      double c[3];
      mat_vec(R, b->cols + 3 * k, c);
      double s = clampd(ocean_eta(o, p[0] + c[0], p[1] + c[1], t) - (p[2] + c[2]), 0.0,
                        b->col_height);
      if (s <= 0.0) continue;
      const double* cv = b->col_sec + 10 * k;
      const double* cq = cv + 5;
      const double e = (s < T ? s : T) * invT;
      double v = e * (cv[0] + e * (cv[1] + e * (cv[2] + e * (cv[3] + e * cv[4]))));
      double q = e * e * (cq[0] + e * (cq[1] + e * (cq[2] + e * (cq[3] + e * cq[4]))));
      if (s > T) {
        const double a = b->col_area[k];
        v += a * (s - T);
        q += 0.5 * a * (s * s - T * T);
      }
      vsub += v;
      mx += c[1] * v + q * ay;
      my -= c[0] * v + q * ax;
    }
    const double w0 = rho * g;
    double Fb[3] = {0, 0, w0 * vsub}, Mb[3] = {w0 * mx, w0 * my, 0};
    add_wrench(qf, R, p, Fb, Mb, p);
    frac = clampd(vsub / b->design_volume, 0.0, 1.0);
  }
  if (frac <= 0.0) return;

  /* Body-frame relative velocity nu_r = [R^T (v - v_c); omega]. */
  double vrel_w[3] = {qv[0] - uc[0], qv[1] - uc[1], qv[2] - uc[2]}, vr[3];
  mat_t_vec(R, vrel_w, vr);
  const double* w = qv + 3;
  const double nu[6] = {vr[0], vr[1], vr[2], w[0], w[1], w[2]};

  /* Damping (body frame). */
  double tau[6];
  for (int i = 0; i < 6; i++) {
    tau[i] = -(b->lin_damp[i] + b->quad_damp[i] * fabs(nu[i])) * nu[i] * frac;
  }
  if (b->cf_strips > 0) {
    /* cross-flow drag (Fossen eq. 6.114) as gnc.py crossFlowDrag sums it: n + 1 stations
     * x = -L/2 .. L/2, each weighted dx = L/n */
    const double dx = b->cf_length / b->cf_strips, k = 0.5 * rho * b->cf_draft_cd * dx * frac;
    double Y = 0.0, N = 0.0;
    for (int i = 0; i <= b->cf_strips; i++) {
      const double x = -0.5 * b->cf_length + i * dx, vx = vr[1] + x * w[2];
      const double f = fabs(vx) * vx;
      Y -= f;
      N -= x * f;
    }
    tau[1] += k * Y;
    tau[5] += k * N;
  }
  /* Added-mass Coriolis and centripetal terms -C_A(nu_r) nu_r (Fossen eq. 6.43), plus the
   * rotating-frame part M_A (omega x v_r) of -M_A d/dt(v_r). */
  const double* A = b->added_mass;
  double Av[3] = {A[0] * vr[0], A[1] * vr[1], A[2] * vr[2]};
  double Aw[3] = {A[3] * w[0], A[4] * w[1], A[5] * w[2]};
  double c1[3], c2[3], c3[3], wxv[3];
  cross(Av, w, c1);
  cross(Av, vr, c2);
  cross(Aw, w, c3);
  cross(w, vr, wxv);
  for (int i = 0; i < 3; i++) {
    tau[i] += (c1[i] + A[i] * wxv[i]) * frac;
    tau[3 + i] += (c2[i] + c3[i]) * frac;
  }
  double Fw[3], Mw[3];
  mat_vec(R, tau, Fw);
  mat_vec(R, tau + 3, Mw);

  /* Translational added mass not carried by dof_armature: -(R M_A R^T - A_arm) a_prev, and the
   * fluid inertia (rho V + R M_A R^T) Du_c/Dt. */
  double af[3];
  fluid_accel(&wat, af);
  double ab[3], ufb[3], res[3], resw[3];
  mat_t_vec(R, qa, ab);
  mat_t_vec(R, af, ufb);
  for (int i = 0; i < 3; i++) res[i] = (A[i] * ufb[i] - A[i] * ab[i]) * frac;
  mat_vec(R, res, resw);
  const double mfk = b->kind == 0 ? rho * b->volume : 0.0;
  for (int i = 0; i < 3; i++) Fw[i] += resw[i] + b->armature[i] * qa[i] + mfk * frac * af[i];
  add_wrench(qf, R, p, Fw, Mw, p);
}

void hydro_apply(const mjModel* m, mjData* d, const HydroModel* hm) {
  for (int k = 0; k < hm->n_bodies; k++) body_forces(m, d, hm, hm->bodies + k);
}

void hydro_passive(const mjModel* m, mjData* d) {
  for (int i = 0; i < MAX_MODELS; i++) {
    if (g_models[i] == m) { hydro_apply(m, d, g_params[i]); return; }
  }
  if (g_previous) g_previous(m, d);
}
