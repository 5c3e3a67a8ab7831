within FlexibleArm.Functions;
function tipConditions "Tip boundary conditions applied to A and B (moment row r2, shear row r3)"
  input Real lambda "beta L";
  input Real mu "m_tip/(rho_l L)";
  input Real j "J_tip/(rho_l L^3)";
  output Real r2a "phi''/beta^2 - j lambda^3 phi'/beta for phi = A, at the tip";
  output Real r2b "the same for phi = B";
  output Real r3a "phi'''/beta^3 + mu lambda phi for phi = A, at the tip";
  output Real r3b "the same for phi = B";
protected
  Real a0, b0, a1, b1, a2, b2, a3, b3;
algorithm
  (a0, b0) := basis(lambda, lambda, 0);
  (a1, b1) := basis(lambda, lambda, 1);
  (a2, b2) := basis(lambda, lambda, 2);
  (a3, b3) := basis(lambda, lambda, 3);
  r2a := a2 - j*lambda^3*a1;
  r2b := b2 - j*lambda^3*b1;
  r3a := a3 + mu*lambda*a0;
  r3b := b3 + mu*lambda*b0;
end tipConditions;
