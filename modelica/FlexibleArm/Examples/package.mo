within FlexibleArm;
package Examples "Self-contained experiments: every input is generated inside the model"
end Examples;
