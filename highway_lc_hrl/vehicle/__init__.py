"""highway-env vehicles: lane-keeping IDM traffic and the Pure-Pursuit ego."""

__all__: list[str] = []
