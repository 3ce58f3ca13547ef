"""Train the car-following module: QuadraticQ on ``car-following-v0`` (reward R_C, eq. (8)-(10)).

python -m train.car_following --seed 0 --preset fast --out runs/car_following
"""

from train.longitudinal import main

if __name__ == "__main__":
    main("car_following", __doc__ or "")
