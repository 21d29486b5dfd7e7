"""The mobile-robot experiments of chapters 4 and 5: the in-process simulator of both agents,
the tables in the thesis's layout and the plots."""
