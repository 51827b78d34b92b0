//! LIGO foton filter files: reader, writer, merge, check (in progress, helper D).
