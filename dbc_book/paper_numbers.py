"""The numbers the paper reports (Chen et al., ICML 2024), to put beside ours.

These are the paper's results, copied from its tables; nothing here was
measured by this project.
"""

# Table 1: success rate (%) for goal tasks, return for WALKER; mean and std over 3 seeds.
# Per task, the four methods in the order of TABLE1_METHODS, each (mean, std).
TABLE1_METHODS = ("BC", "Implicit BC", "Diffusion Policy", "DBC")
_TABLE1_ROWS = {
    "maze": ((79.35, 5.05), (81.43, 4.88), (73.34, 5.30), (86.99, 2.84)),
    "fetch_pick": ((69.15, 5.00), (72.27, 6.71), (74.37, 3.80), (88.71, 6.46)),
    "fetch_push": ((66.02, 6.88), (77.70, 4.42), (86.93, 3.26), (89.50, 3.99)),
    "hand_rotate": ((55.48, 3.97), (14.52, 3.04), (58.59, 2.85), (60.34, 4.60)),
    "walker": ((7066.61, 22.79), (685.92, 150.26), (6429.87, 356.70), (7057.42, 36.19)),
}
TABLE1 = {(m, t): v for t, row in _TABLE1_ROWS.items() for m, v in zip(TABLE1_METHODS, row)}
WALKER_EXPERT_RETURN = 7063.72

# Table 2: MAZE success rate (%) with each generative model as the guide, with and
# without L_BC; (guide, "with BC" | "without BC") -> (mean, std) over 3 seeds.
TABLE2 = {
    ("BC", "with BC"): (79.35, 5.05),
    ("EBM", "without BC"): (49.09, 15.15),
    ("EBM", "with BC"): (80.00, 4.06),
    ("VAE", "without BC"): (48.47, 7.57),
    ("VAE", "with BC"): (82.31, 5.84),
    ("GAN", "without BC"): (50.29, 8.27),
    ("GAN", "with BC"): (71.64, 5.50),
    ("DM", "without BC"): (53.51, 4.20),
    ("DM", "with BC"): (86.99, 2.84),
}

# Table 3: MAZE success rate (%) against λ.
TABLE3 = {1: (85.40, 4.37), 2: (85.64, 3.69), 5: (86.99, 2.84), 10: (85.46, 4.47),
          20: (85.17, 2.61)}

# Section 5.6.2: DBC with L_agent alone (no normalization by L_expert) on MAZE.
UNNORMALIZED_MAZE = 80.20

# Section 5.3: evaluation episodes per second on MAZE, one RTX 3080 Ti.
INFERENCE_EPISODES_PER_SECOND = {"Implicit BC": 9.92, "Diffusion Policy": 1.38, "DBC": 30.79}


def maze_paper_value(method: str) -> float | None:
    """The paper's MAZE success rate (%) for ``BC`` or ``DBC`` (Table 1)."""
    entry = TABLE1.get((method, "maze"))
    return entry[0] if entry else None

# Section 5.4 (Fig. 4): the paper states these claims with figures, not numbers.
SECTION54_CLAIMS = {
    "generalization": {
        "bc_unseen": "π_BC fails to reach the unseen goals around (1, 1), (1, 3), (1, 5)",
        "dm_unseen": "π_DM (L_DM only) extrapolates to the unseen goals to some extent",
    },
    "spiral": {
        "bc_follows": "π_BC follows the expert's spiral trajectories closely",
        "dm_deviates": "π_DM (L_DM only) deviates from the expert's trajectories",
        "dm_samples": "the diffusion model's action samples do not concentrate on the "
                      "four expert action points",
    },
}
