within FlexibleArm.Functions;
function clampedRoots "First n roots lambda = beta L of the clamped frequency equation"
  input Integer n "number of modes";
  input Real mu "m_tip/(rho_l L)";
  input Real j "J_tip/(rho_l L^3)";
  output Real lambda[n];
protected
  constant Integer bisections = 80 "halvings of each bracket";
  Real lo "scan position";
  Real hi;
  Real flo;
  Real fhi;
  Real a "bracket being bisected";
  Real b;
  Real fa;
  Real fm;
  Real mid;
  Integer found "roots found so far";
  Integer halvings "-1 while scanning, else halvings done on the bracket";
algorithm
  // The scan starts below Dunkerley's lower bound on the fundamental,
  //   1/lambda_1^4 <= 1/1.8751^4 + mu/3 + j,
  // and steps by 0.5 % of lambda (at most 0.01); a sign change is bisected.
  // One loop does both, as a small state machine (scanning or bisecting).
  lo := 0.5*(1/12.3624 + mu/3 + j)^(-0.25);
  flo := characteristic(lo, mu, j);
  hi := lo;
  fhi := flo;
  a := lo;
  b := lo;
  fa := flo;
  mid := lo;
  fm := flo;
  found := 0;
  halvings := -1;
  lambda := zeros(n);
  for step in 1:20000 loop
    if found >= n then
      found := found;
    elseif halvings >= 0 then
      mid := 0.5*(a + b);
      fm := characteristic(mid, mu, j);
      if (fm < 0) == (fa < 0) then
        a := mid;
        fa := fm;
      else
        b := mid;
      end if;
      halvings := halvings + 1;
      if halvings >= bisections then
        found := found + 1;
        lambda[found] := 0.5*(a + b);
        halvings := -1;
        lo := hi;
        flo := fhi;
      else
        halvings := halvings;
      end if;
    else
      hi := lo + min(0.01, 0.005*lo);
      fhi := characteristic(hi, mu, j);
      if (flo < 0) <> (fhi < 0) then
        a := lo;
        b := hi;
        fa := flo;
        halvings := 0;
      else
        lo := hi;
        flo := fhi;
      end if;
    end if;
  end for;
end clampedRoots;
