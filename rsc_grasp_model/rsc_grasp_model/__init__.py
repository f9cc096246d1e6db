"""Contact-centric grasp model: grasp matrix G, hand Jacobian J (Pinocchio), internal-force null space, graspability and controllability."""
