"""QuickGrasp: deterministic antipodal grasp planning on point clouds."""
