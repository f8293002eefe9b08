"""QuickGrasp testbed: MuJoCo scenes, a virtual D455, and grasp trials."""
