"""Road generator FMUs: ISO 8608 random roads, test obstacles and measured profiles.

Road               constant speed (parameter); the distance is start_distance + speed * t
RoadVariableSpeed  speed is an input, the distance a state

Both share one C core (road_core.c) that knows the road only as a function of
distance: ISO 8608 and power-law random roads by harmonic synthesis, brick, step,
cosine bump, pothole, swept sine, and measured CSV profiles."""
