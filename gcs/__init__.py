"""Ground control station: fleet view, search strategies, mission dispatch, reports."""
