# fluid part: solver (files listed here)
