# fluid tests: solver
