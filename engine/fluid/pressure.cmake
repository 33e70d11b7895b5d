# fluid part: pressure (files listed here)
