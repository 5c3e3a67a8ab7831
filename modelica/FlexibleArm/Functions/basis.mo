within FlexibleArm.Functions;
function basis "A and B of the clamped eigenfunction and their derivatives with respect to u = beta x"
  input Real u "beta x";
  input Real lambda "beta L";
  input Integer k "order of the derivative, 0 to 3";
  output Real a "d^k A / du^k";
  output Real b "d^k B / du^k";
protected
  Real e1;
  Real e2;
  Real el;
algorithm
  e1 := exp(-u);
  e2 := exp(-(lambda - u));
  el := exp(-lambda);
  if k == 0 then
    a := e1 - cos(u) + sin(u);
    b := e2 - el*(cos(u) + sin(u));
  elseif k == 1 then
    a := -e1 + sin(u) + cos(u);
    b := e2 + el*(sin(u) - cos(u));
  elseif k == 2 then
    a := e1 + cos(u) - sin(u);
    b := e2 + el*(cos(u) + sin(u));
  else
    a := -e1 - sin(u) - cos(u);
    b := e2 - el*(sin(u) - cos(u));
  end if;
end basis;
