"""Train the gap-adjustment module: QuadraticQ on ``gap-adjustment-v0`` (reward R_A, eq. (11)-(13)).

python -m train.gap_adjustment --seed 0 --preset fast --out runs/gap_adjustment
"""

from train.longitudinal import main

if __name__ == "__main__":
    main("gap_adjustment", __doc__ or "")
