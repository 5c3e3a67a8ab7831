within FlexibleArm.Examples;
model PDTracking "PD feedback of the tip angle tracking the paper's reference sin(pi t/3): the closed-loop part of the learning law"
  parameter Real psi1(unit = "N.m/rad") = 0.5 "proportional gain";
  parameter Real phi1(unit = "N.m.s/rad") = 0.02 "derivative gain";
  FlexibleArm.Arm arm;
  Real y_d(unit = "rad") "reference tip angle";
  Real e(unit = "rad") "tip error y_d - tip_angle";
  Real tip_speed(unit = "rad/s") "d tip_angle / dt";
equation
  y_d = sin(3.14159265358979323846*time/3);
  e = y_d - arm.tip_angle;
  tip_speed = arm.hub_speed + arm.phi_tip*arm.qd/arm.L;
  arm.tau = psi1*e + phi1*(3.14159265358979323846/3*cos(3.14159265358979323846*time/3) - tip_speed);
  arm.tau_dist = 0;
  annotation (experiment(StartTime = 0, StopTime = 6, Interval = 0.001));
end PDTracking;
