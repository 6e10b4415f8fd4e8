mod igr;
mod pairs;
