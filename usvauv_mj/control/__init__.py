"""Low-level control: T200 thrusters, thrust allocation, PID autopilots, USV guidance, and the
autopilots' whole control step in one native call (:mod:`usvauv_mj.control.native_step`)."""
