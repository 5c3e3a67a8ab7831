within FlexibleArm.Functions;
function modeShape "Value at u = beta x of the eigenfunction c A + d B, or of its k-th u-derivative"
  input Real u;
  input Real lambda;
  input Real c;
  input Real d;
  input Integer k;
  output Real phi;
protected
  Real a, b;
algorithm
  (a, b) := basis(u, lambda, k);
  phi := c*a + d*b;
end modeShape;
