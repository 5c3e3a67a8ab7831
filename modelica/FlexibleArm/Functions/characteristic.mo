within FlexibleArm.Functions;
function characteristic "Frequency determinant of the clamped link with payload; zero at its natural frequencies"
  input Real lambda "beta L";
  input Real mu "m_tip/(rho_l L)";
  input Real j "J_tip/(rho_l L^3)";
  output Real det;
protected
  Real r2a, r2b, r3a, r3b;
algorithm
  (r2a, r2b, r3a, r3b) := tipConditions(lambda, mu, j);
  det := r2a*r3b - r2b*r3a;
end characteristic;
