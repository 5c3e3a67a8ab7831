within;
package FlexibleArm "Single flexible link on a motor hub with a tip payload (assumed modes, Euler-Bernoulli)"
  annotation (
    version = "0.1.0",
    Documentation(info = "<html>
<p>A single flexible link clamped to a motor hub that turns in the horizontal
plane, with a payload (mass and rotary inertia) at its tip: the plant of
Dong et al., open-closed-loop PD iterative learning control corrected with the
angular relationship of output vectors. The same model, names, units and
defaults as the FMUs that the project's Python builder <code>fmu_build</code>
makes from C.</p>
<ul>
<li><a href=\"modelica://FlexibleArm.Arm\">Arm</a>: the plant, inputs <code>tau</code>,
<code>tau_dist</code>; outputs <code>tip_angle</code>, <code>hub_angle</code>,
<code>hub_speed</code>, <code>tip_deflection</code>.</li>
<li><a href=\"modelica://FlexibleArm.Functions\">Functions</a>: the modal data from the
physical parameters (frequency equation and mode shapes).</li>
<li><a href=\"modelica://FlexibleArm.Examples\">Examples</a>: a torque-pulse free response and
PD feedback tracking the paper's reference sin(pi t/3).</li>
</ul>
</html>"));
end FlexibleArm;
