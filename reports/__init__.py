"""shadebench reports: tables, plots and the HTML page, made from results files only."""
