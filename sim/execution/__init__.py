"""Execution: the gripper contract, IK, motion, the grasp rollout and its metrics; never renders, never plans."""
