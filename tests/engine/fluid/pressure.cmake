# fluid tests: pressure
