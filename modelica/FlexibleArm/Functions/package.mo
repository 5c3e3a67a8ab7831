within FlexibleArm;
package Functions "Modal data of the link clamped at the hub and carrying the payload"
  annotation (Documentation(info = "<html>
<p>The shape functions are the exact eigenfunctions of the link clamped at the
hub with the payload at its tip, in terms of u = beta x and lambda = beta L:</p>
<pre>
phi(u) = c A(u) + d B(u),
A(u) = exp(-u) - cos(u) + sin(u),
B(u) = exp(-(lambda - u)) - exp(-lambda) (cos(u) + sin(u)),
</pre>
<p>which satisfy phi(0) = phi'(0) = 0 and whose every term stays bounded by 2 on
the link, so high modes keep their digits (a cosh/sinh form grows like
exp(lambda)). The tip conditions</p>
<pre>
EI phi''(L) = J_tip w^2 phi'(L),   EI phi'''(L) = -m_tip w^2 phi(L),   w^2 = EI beta^4/rho_l
</pre>
<p>give a 2 x 2 system in (c, d) whose determinant vanishes at the natural
frequencies. Functions use <code>for</code> loops with fixed bounds and
<code>if</code>, nothing else, so that every Modelica tool (rumoca included) runs them.</p>
</html>"));
end Functions;
