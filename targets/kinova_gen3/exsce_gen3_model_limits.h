/*
 * exsce_gen3_model_limits.h - the limits of the robot model, compiled into the robif.
 *
 * Configuration (robot.conf, environment, command line) may only tighten these: a looser
 * torque or velocity limit is refused unless --allow-loosening-limits is given.
 *
 * This copy holds the Kinova Gen3 7-DoF hardware limits (ros2_kortex gen3_macro.xacro:
 * 39 N.m and 1.3963 rad/s (80 deg/s) on the large actuators 1-4, 9 N.m and 1.2218 rad/s
 * (70 deg/s) on the small actuators 5-7). `exsce-gen --target kinova_gen3` writes this file
 * into the generated project with the limits of the model it generates for.
 */
#ifndef EXSCE_GEN3_MODEL_LIMITS_H
#define EXSCE_GEN3_MODEL_LIMITS_H

#define EXSCE_GEN3_MODEL_NAME "Kinova Gen3 hardware"
/* N.m, joints 1..7 */
#define EXSCE_GEN3_MODEL_TORQUE_LIMITS {39.0, 39.0, 39.0, 39.0, 9.0, 9.0, 9.0}
/* rad/s, joints 1..7 */
#define EXSCE_GEN3_MODEL_VELOCITY_LIMITS {1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218}

#endif
