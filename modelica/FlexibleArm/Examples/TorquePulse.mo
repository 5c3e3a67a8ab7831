within FlexibleArm.Examples;
model TorquePulse "Free response of the arm to a 1 N.m torque pulse on [0.1 s, 0.3 s)"
  parameter Real amplitude(unit = "N.m") = 1 "pulse torque";
  parameter Real t_on(unit = "s") = 0.1 "pulse start";
  parameter Real t_off(unit = "s") = 0.3 "pulse end";
  FlexibleArm.Arm arm;
equation
  arm.tau = if time >= t_on and time < t_off then amplitude else 0;
  arm.tau_dist = 0;
  annotation (experiment(StartTime = 0, StopTime = 2, Interval = 0.001));
end TorquePulse;
