mod igr;
mod pairs;
mod pose;
