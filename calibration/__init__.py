"""The calibration itself, pure numpy/scipy: centres of rotation (`cor`), the personalised model (`personalised`),
joint angles (`angles`), glove sensor models (`glove`), checks (`checks`), outputs (`output`), live use (`live`),
re-donning (`redon`), and the whole pipeline of one session (`pipeline`) and of a study (`batch`)."""
