std_msgs/Header header
uint8 num_rx
uint8 num_tx
int8[] tx_order
uint32 num_adc_samples_per_chirp
uint32 num_chirps_per_frame
uint32 adc_sample_frequency # in Hz
float32 start_frequency # in Hz
float32 idle_time # in seconds
float32 adc_start_time # in seconds
float32 ramp_end_time # in seconds
float32 frequency_slope # in Hz/s
int16[] samples
