# fluid part: surface (files listed here)
