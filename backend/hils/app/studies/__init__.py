"""The console's studies (issue 16): their rows (``study_store``) and their runs on Dask
(``study_manager``); the document format and the runner are ``hils.studies``."""
