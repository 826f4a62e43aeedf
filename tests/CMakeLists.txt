add_executable(himm-make-episode tools/make_episode.cc)
target_link_libraries(himm-make-episode PRIVATE himm_common opencv_imgcodecs opencv_imgproc CLI11::CLI11)
