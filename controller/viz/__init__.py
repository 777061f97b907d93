"""What a run looks like: the trajectory figure (``plots``), the recording of the live view (``recording``), its
replay in the browser (``replay``), animations (``animate``) and Rerun files (``rerun_export``)."""
