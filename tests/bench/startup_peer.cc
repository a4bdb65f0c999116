// A program that does nothing: linked with nothing, or (startup_old_links) with the libraries
// efase linked before (OpenCV's core, imgproc, imgcodecs, videoio, and libpq), so that
// startup_bench shows what loading them costs.
int main() { return 0; }
