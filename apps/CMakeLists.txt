add_subdirectory(ehss_sim)
