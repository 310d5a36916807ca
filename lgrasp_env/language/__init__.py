"""Instructions: templates and referring expressions that name one object uniquely."""
