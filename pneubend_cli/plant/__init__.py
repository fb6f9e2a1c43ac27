"""The simulated actuator: physics of valve, chamber air, hysteresis, mechanics and sensors.

Each module holds one physical part as a frozen parameter tuple and pure compiled
functions of (parameters, state, input); `actuator` composes them into one plant.
"""
