# fluid tests: surface
