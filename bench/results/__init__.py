"""The results document: its format (schema), typed rows and document, the shared vocabulary, the error base and
the one atomic writer. Standard library and numpy only: every package may import it."""
