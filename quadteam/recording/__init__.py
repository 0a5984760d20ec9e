"""Recording a team's messages, reading a log back as time series, exporting it."""
