"""The operator's view: snapshot builder, live publisher, HTTP server and the page."""
