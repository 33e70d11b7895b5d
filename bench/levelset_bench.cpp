// Corrode's level-set corrosion step (filled in when the level-set core lands).
